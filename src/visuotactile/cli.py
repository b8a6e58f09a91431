"""The ``visuotactile`` command (its contract: docs/architecture.md, "The command line").

Each subcommand's flags are declared here, in one block per command, and its work is done by
a ``run_cli(args) -> int`` function in the module that owns the concept; that module is
imported only when its command runs, so ``visuotactile --help`` stays fast and the heavy
optional parts (torch, MuJoCo) load only where they are used.

Bad input raises :class:`visuotactile.errors.InputError`; it is printed as one line on stderr
and the command exits with status 2, never with a traceback.
"""
from __future__ import annotations

import argparse
import importlib
import json
import shlex
import sys

from .errors import InputError, one_line

__all__ = ["main", "build_parser"]



#: help of --ranking (grasp plan and grasp evaluate)
RANKING_HELP = ("grasp ranking: energy (GraspIt!'s), confidence (the network's confidence at "
                "the contacts), robust (quality under +-5 mm / +-5 deg palm errors), lift (a "
                "simulated lift of the shape planned on), combined (confidence+robust), or "
                "levers joined by '+' (default lift with the physics extra installed, else "
                "energy; see docs/results/grasping/ranking_ablation_tabletop.md)")

def _dispatch(module: str, func: str = "run_cli"):
    def run(args):
        mod = importlib.import_module(f"visuotactile.{module}")
        return getattr(mod, func)(args)
    return run


def _hparam(text: str) -> tuple[str, object]:
    """``KEY=VALUE`` of ``--hparam``; the value is read as JSON (``1``, ``true``, ``0.5``)."""
    key, sep, value = text.partition("=")
    if not sep or not key.strip():
        raise argparse.ArgumentTypeError(f"expected KEY=VALUE (e.g. refine=1); got {text!r}")
    try:
        value = json.loads(value)
    except json.JSONDecodeError:
        pass  # a bare word stays a string
    return key.strip(), value


def _add_engine(p, tasks: str) -> None:
    """``--engine`` and ``--address`` (visuotactile.engine) of a command whose work is ``tasks``."""
    p.add_argument("--engine", choices=["local", "ray"], default="local",
                   help=f"where the {tasks} run: local worker processes, or Ray tasks (a Ray "
                        "started here with --workers CPUs, or the cluster at --address; "
                        "pip install 'visuotactile[cluster]')")
    p.add_argument("--address", default=None, metavar="HOST:PORT",
                   help="with --engine ray: a running Ray cluster (e.g. the head node's "
                        "HOST:6379, or auto)")


def _add_demo(sub) -> None:
    """``visuotactile demo``."""
    p = sub.add_parser("demo", help="run the main job on built-in procedural objects")
    p.add_argument("--out", default="demo_out", help="output folder (default: demo_out)")
    p.add_argument("--seed", type=int, default=0, help="seed of the objects and views (default 0)")
    p.set_defaults(func=_dispatch("experiments.demo"))


def _add_dataset(sub) -> None:
    """``visuotactile dataset build|info|merge``."""
    p = sub.add_parser("dataset", help="build or inspect a triplet dataset (HDF5)")
    dsub = p.add_subparsers(dest="dataset_command", metavar="ACTION")
    dsub.required = True
    b = dsub.add_parser("build", help="render views, simulate touch, voxelise truth")
    src = b.add_mutually_exclusive_group(required=True)
    src.add_argument("--meshes", help="folder of meshes (.stl/.ply/.obj, or the YCB layout)")
    src.add_argument("--shapes", type=int, metavar="N", help="N objects of a geometric-shapes set (see --shapes-variant)")
    src.add_argument("--procedural", type=int, metavar="N", help="N procedural household-like objects")
    b.add_argument("--shapes-variant", choices=["continuous", "hypotheses"], default="continuous",
                   help="with --shapes: random sizes, or the paper's few geometry hypotheses")
    b.add_argument("--categories", metavar="A,B,...", default=None,
                   help="with --procedural: draw only these categories (box, can, ball, cone, "
                        "torus, superquadric, bottle, cup, mug, bowl, vase; default all)")
    b.add_argument("--out", required=True, help="output FILE.h5")
    b.add_argument("--views-per-mesh", type=int, default=None,
                   help="views sampled per mesh from the paper's 726 orientations (default: all 726)")
    b.add_argument("--holdout-meshes", type=float, default=0.2, metavar="FRACTION",
                   help="fraction of meshes kept out of training (default 0.2)")
    b.add_argument("--holdout-views", type=float, default=0.2, metavar="FRACTION",
                   help="fraction of training meshes' views kept as holdout views (default 0.2)")
    b.add_argument("--seed", type=int, default=0,
                   help="seed of every draw: splits, views, noise, touches (default 0)")
    b.add_argument("--workers", type=int, default=None, help="worker processes (default: CPU count)")
    _add_engine(b, "per-mesh tasks")
    b.add_argument("--noise", choices=["none", "kinect", "mixed"], default="none",
                   help="depth noise: none, the Kinect model, or either drawn per view")
    b.add_argument("--touches", type=int, default=40, help="Algorithm 1 touch samples per view")
    b.add_argument("--touch-model", choices=["algorithm1", "hand", "mixed"], default="algorithm1",
                   help="Algorithm 1 on the truth (the paper's training data), guarded moves of "
                        "the simulated hand behind the object, or either drawn per view")
    b.add_argument("--moves", default="0:10", metavar="MIN:MAX",
                   help="guarded moves per view of the hand model, drawn uniformly (default 0:10)")
    b.add_argument("--contact-error", type=float, default=0.003, metavar="METRES",
                   help="standard deviation per axis of the hand's contact-localisation error "
                        "(default 0.003)")
    b.add_argument("--distance", default="1.0", metavar="MIN:MAX",
                   help="camera-to-object distance in metres, or a range drawn per view "
                        "(default 1.0, the paper's)")
    b.set_defaults(func=_dispatch("dataset.build"))
    i = dsub.add_parser("info", help="counts per split, occupancy statistics, build configuration")
    i.add_argument("file", help="a triplet FILE.h5")
    i.set_defaults(func=_dispatch("dataset.info"))
    mg = dsub.add_parser("merge", help="concatenate triplet files (each keeps its splits)")
    mg.add_argument("inputs", nargs="+", help="two or more FILE.h5")
    mg.add_argument("--out", required=True, help="merged FILE.h5")
    mg.set_defaults(func=_dispatch("dataset.merge"))


def _add_train(sub) -> None:
    """``visuotactile train``."""
    p = sub.add_parser("train", help="train a completion network")
    p.add_argument("--data", required=True, help="dataset FILE.h5")
    p.add_argument("--inputs", choices=["depth", "tactile", "depth+tactile"], default="depth+tactile",
                   help="which sensors the network sees (default depth+tactile)")
    p.add_argument("--out", required=True, help="output MODEL.pt")
    p.add_argument("--arch", default=None, help="architecture name (default: the project's own)")
    p.add_argument("--steps", type=int, default=None,
                   help="optimizer steps (default: the architecture's; may grow on a resume)")
    p.add_argument("--batch-size", type=int, default=32, help="views per step (default 32)")
    p.add_argument("--lr", type=float, default=None,
                   help="Adam's learning rate (default: the architecture's; 1e-4, the paper's, "
                        "for varley2017)")
    p.add_argument("--schedule", choices=["constant", "cosine"], default="constant",
                   help="learning rate: constant (the paper) or cosine decay to zero at --steps")
    p.add_argument("--eval-every", type=int, default=None,
                   help="steps between evaluations and best-checkpoint choices (default 100, "
                        "the original's epoch)")
    p.add_argument("--channels", choices=["merged", "separate", "offsets", "separate+offsets"],
                   default="merged",
                   help="one merged occupancy channel (the paper), depth and touch as two "
                        "channels, or the merged channel and the depth points' sub-voxel "
                        "offsets (needs a dataset built by this version), or depth and touch "
                        "apart with the offsets")
    p.add_argument("--width", type=float, default=None, help="width factor of the architecture")
    p.add_argument("--hparam", type=_hparam, action="append", default=[], metavar="KEY=VALUE",
                   help="another hyper-parameter of the architecture, e.g. refine=1 (repeatable)")
    p.add_argument("--seed", type=int, default=0,
                   help="seed of the initial weights, batches and augmentation (default 0)")
    p.add_argument("--device", default=None, help="torch device (default: cuda if present)")
    p.add_argument("--threads", type=int, default=None,
                   help="CPU threads of torch (default: torch's; not part of the run, so a "
                        "resume may change it)")
    p.add_argument("--touch-augment", action="store_true",
                   help="fresh touches for each training view at every access: new Algorithm 1 "
                        "touches, or a random subset of the recorded guarded moves")
    p.add_argument("--touch-drop", type=float, default=0.0, metavar="P",
                   help="with --touch-augment, the rate at which a training view loses all its "
                        "touches (default 0)")
    p.add_argument("--mirror-augment", action="store_true",
                   help="map each training view by a random mirror symmetry of the grid")
    p.add_argument("--loss", choices=["bce", "bce+lovasz"], default="bce",  # losses.LOSSES
                   help="voxel-wise cross-entropy (the paper), or that plus the Lovasz hinge, "
                        "a surrogate of the Jaccard score")
    p.add_argument("--precision", choices=["fp32", "bf16"], default="fp32",
                   help="bf16: bfloat16 mixed precision, about 2x faster on CPUs with "
                        "AVX512-BF16 or AMX (weights stay float32)")
    p.add_argument("--init", default=None, metavar="MODEL",
                   help="fine-tune: start from these weights (a shipped name, cnn or "
                        "depth-cnn, or a .pt of 'visuotactile train') of the same network, "
                        "or of one with fewer attention layers (--hparam layers=N grows it); "
                        "refused if they saw a mesh the data holds out")
    p.add_argument("--warmup", type=int, default=0, metavar="N",
                   help="raise the learning rate linearly from zero over the first N steps "
                        "(default 0; give one with --init)")
    p.set_defaults(func=_dispatch("train"))


def _add_complete(sub) -> None:
    """``visuotactile complete``."""
    p = sub.add_parser("complete", help="complete a shape from a depth cloud and optional touches")
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--depth", help="depth CLOUD (.ply, .pcd, .xyz, .npy), camera frame, metres")
    src.add_argument("--depth-image", metavar="IMAGE",
                     help="a depth IMAGE instead (.png 16-bit millimetres, .npy or .tif metres); "
                          "needs --intrinsics")
    src.add_argument("--bag", metavar="REC",
                     help="a ROS recording instead (ROS 1 .bag, ROS 2 bag folder, .db3 or "
                          ".mcap); needs --topic")
    p.add_argument("--topic", metavar="TOPIC",
                   help="with --bag: the depth topic, a sensor_msgs/PointCloud2 (camera "
                        "optical frame) or a depth sensor_msgs/Image (16UC1 mm, 32FC1 m)")
    p.add_argument("--info-topic", metavar="TOPIC",
                   help="with --bag and an Image topic: its sensor_msgs/CameraInfo (default: "
                        "camera_info beside the image, e.g. /camera/depth/camera_info)")
    p.add_argument("--touch-topic", metavar="TOPIC",
                   help="with --bag: touches, geometry_msgs/PointStamped (all up to --time) "
                        "or a sensor_msgs/PointCloud2 (the nearest), in the depth's frame")
    p.add_argument("--time", type=float, metavar="T",
                   help="with --bag: seconds from the recording's start; the message nearest "
                        "it is read (default: the depth topic's first message)")
    p.add_argument("--intrinsics", metavar="FILE",
                   help="camera intrinsics of --depth-image: JSON (fx fy cx cy width height) "
                        "or a ROS CameraInfo YAML")
    p.add_argument("--mask", metavar="IMAGE",
                   help="with --depth-image (or a --bag Image): only pixels where this image "
                        "is non-zero")
    p.add_argument("--scene", action="store_true",
                   help="with --depth-image or --bag: the depth shows a table scene; remove "
                        "the support plane and complete one object (the one nearest the image "
                        "centre, or at --pixel)")
    p.add_argument("--pixel", default=None, metavar="U,V",
                   help="with --scene: complete the object seen at this pixel (column, row)")
    p.add_argument("--camera-pose", default=None, metavar="FILE",
                   help="camera-to-world pose (4x4 text or JSON), for --frame world")
    p.add_argument("--frame", choices=["camera", "world"], default="camera",
                   help="frame of the written mesh (world needs --camera-pose; default camera)")
    p.add_argument("--depth-scale", type=float, default=None, metavar="METRES",
                   help="with --depth-image: metres per stored unit (default: 0.001 for "
                        "integer images, 1 for float ones)")
    p.add_argument("--tactile", default=None, help="tactile CLOUD")
    p.add_argument("--sweeps", default=None, metavar="SWEEPS.json",
                   help="what the guarded moves that made the touches swept (camera frame; a "
                        "JSON list of {start_pose, stop_pose, spread_rad, closed_joints}): cnn's "
                        "surface is carved where the hand went before it touched")
    p.add_argument("--method", default="cnn",
                   help="cnn (the paper's), depth-cnn, partial, convex-hull or gpis (default cnn)")
    p.add_argument("--model", action="append", default=None, metavar="MODEL.pt",
                   help="the network (default: the shipped weights); repeat it to complete "
                        "with the mean of several (an ensemble), each weighted by an optional "
                        "@WEIGHT suffix: --model cnn@0.7 --model depth-cnn@0.3")
    p.add_argument("--symmetric", action="store_true",
                   help="network methods: average the network over the grid's 8 mirror images "
                        "(more accurate, about 2x the network's time)")
    p.add_argument("--precision", choices=["fp32", "bf16"], default="fp32",
                   help="network methods: run the network in bfloat16, about 3x faster on "
                        "CPUs with AVX512-BF16 or AMX")
    p.add_argument("--out", required=True, help="output MESH (.ply, .obj, .stl)")
    p.add_argument("--report", default=None, help="write a JSON report with timings")
    p.add_argument("--html", default=None, metavar="PAGE.html",
                   help="also write an offline 3D page of the depth cloud, the touches and "
                        "the completion (plotly.js embedded)")
    p.add_argument("--next-move", default=None, metavar="MOVE.json",
                   help="network methods: also write the guarded move to make next (active "
                        "touch: start pose, approach, spread, travel; above the table with "
                        "--scene; in --frame's frame)")
    p.add_argument("--move-policy", choices=["uncertainty", "candidates"],
                   default="uncertainty",
                   help="with --next-move: the candidate expected to test the most of what the "
                        "completion is unsure of (default), or a random one of them")
    p.add_argument("--candidates", type=int, default=64, metavar="N",
                   help="with --next-move: candidate moves weighed (default 64)")
    p.add_argument("--seed", type=int, default=0,
                   help="with --next-move: seeds the candidates (default 0)")
    p.set_defaults(func=_dispatch("completion.command"))


def _add_scoring(sub) -> None:
    """``visuotactile score`` and ``visuotactile evaluate``."""
    p = sub.add_parser("score", help="40^3 Jaccard of networks (and of their ensemble) on the "
                                     "splits of a triplet file")
    p.add_argument("--model", action="append", required=True, metavar="MODEL",
                   help="a checkpoint or shipped name; repeat to score several networks and "
                        "the mean of their probabilities")
    p.add_argument("--data", required=True, help="triplet FILE.h5")
    p.add_argument("--splits", nargs="+", default=["train", "holdout_view", "holdout_mesh"],
                   help="splits to score (default: all three)")
    p.add_argument("--symmetric", action="store_true",
                   help="average each network over the grid's 8 mirror images")
    p.add_argument("--precision", choices=["fp32", "bf16"], default="fp32",
                   help="arithmetic of the networks (see 'complete --precision')")
    p.add_argument("--max-views", type=int, default=None,
                   help="score an evenly spaced subset of at most this many views per split")
    p.add_argument("--out", default=None, help="also write the scores as JSON here")
    p.set_defaults(func=_dispatch("experiments.grid_scores"))

    p = sub.add_parser("evaluate", help="the paper's Tables I, II and V (time) over a folder of meshes")
    p.add_argument("--meshes", required=True,
                   help="folder of meshes (.stl/.ply/.obj, or the YCB layout) to simulate views of")
    p.add_argument("--views", type=int, default=3,
                   help="views per mesh that pass the paper's filter (default 3)")
    p.add_argument("--seed", type=int, default=0, help="seed of the views and touches")
    p.add_argument("--methods", default="cnn,depth-cnn,partial,convex-hull,gpis",
                   help="comma-separated completion methods (default: all five)")
    p.add_argument("--protocol", choices=["clean", "noisy", "hand", "live"], default=None,
                   help="sensing of the views: clean depth and Algorithm 1 touches, Kinect "
                        "noise, guarded moves of the hand, or both (live, the paper's "
                        "Holdout Live); overrides --noise and --touch")
    p.add_argument("--noise", choices=["none", "kinect"], default="none",
                   help="depth noise (default none)")
    p.add_argument("--touch", choices=["algorithm1", "hand"], default="algorithm1",
                   help="touch model: Algorithm 1 on the truth, or guarded moves of the hand")
    p.add_argument("--moves", default=None, metavar="K[,K...]",
                   help="guarded moves per view (hand touches; default 6); several values, "
                        "e.g. 0,1,2,4,6,10, give a touch curve (table and figure)")
    p.add_argument("--touch-policy", default=None, metavar="P[,P...]",
                   help="how guarded moves are chosen, compared move by move: random (the "
                        "paper's), candidates (a random one of the uncertainty policy's "
                        "candidates), uncertainty (where the completion is least sure), oracle "
                        "(greedy on the true Jaccard; slow, an upper bound); e.g. "
                        "random,uncertainty (hand or live protocol)")
    p.add_argument("--contact-error", type=float, default=0.003, metavar="METRES",
                   help="the hand's contact-localisation error, per axis (default 0.003)")
    p.add_argument("--free-space", action="store_true",
                   help="hand touches: carve cnn's surface where each guarded move's hand "
                        "swept before it touched (a robot knows its hand's path)")
    p.add_argument("--model", action="append", default=[], metavar="METHOD=MODEL.pt",
                   help="complete a network method with these weights instead of the shipped "
                        "ones, e.g. cnn=runs/cnn.pt (repeatable; several files for one method "
                        "run their ensemble, each weighted by an optional @WEIGHT suffix)")
    p.add_argument("--symmetric", action="store_true",
                   help="network methods: average each network over the grid's 8 mirror "
                        "images, as 'complete --symmetric' (more accurate, about 2x the "
                        "network's time)")
    p.add_argument("--split", choices=["all", "holdout_mesh", "train_mesh", "unseen_mesh"],
                   default="all",
                   help="only the meshes of this split of the shipped cnn's training data, e.g. "
                        "holdout_mesh: the 12 YCB meshes it never saw (default all)")
    p.add_argument("--workers", type=int, default=None,
                   help="processes evaluating objects at once (default: 1 locally, every CPU "
                        "with --engine ray)")
    _add_engine(p, "per-object tasks")
    p.add_argument("--out", required=True, help="RESULTS.json")
    p.add_argument("--html", default=None, metavar="PAGE.html|DIR",
                   help="also write offline 3D pages of every method and the truth: PAGE.html "
                        "for the first view of the first mesh, or a folder with the first "
                        "view of each mesh (at most 20)")
    p.set_defaults(func=_dispatch("experiments.evaluate"))


def _add_grasp(sub) -> None:
    """``visuotactile grasp evaluate|plan``."""
    p = sub.add_parser("grasp", help="grasp experiments")
    gsub = p.add_subparsers(dest="grasp_command", metavar="ACTION")
    gsub.required = True
    g = gsub.add_parser("evaluate", help="the paper's Tables III, IV and V (grasping)")
    g.add_argument("--meshes", required=True, help="folder of meshes to simulate views of")
    g.add_argument("--views", type=int, default=2, help="views per mesh (default 2)")
    g.add_argument("--seed", type=int, default=0, help="seed of the views and touches")
    g.add_argument("--methods", default="cnn,depth-cnn,partial,convex-hull,gpis",
                   help="comma-separated completion methods (default: all five); 'truth' "
                        "adds the reference of grasps planned on the true mesh")
    g.add_argument("--protocol", choices=["clean", "noisy", "hand", "live"], default="clean",
                   help="sensing of the views, as in 'evaluate --protocol' (default clean)")
    g.add_argument("--moves", type=int, default=6,
                   help="guarded moves per view with the hand and live protocols (default 6)")
    g.add_argument("--touch-policy", default=None, metavar="P",
                   help="how the --moves guarded moves are chosen for cnn (hand and live "
                        "protocols): random (the paper's, default), candidates, uncertainty "
                        "or oracle, as in 'evaluate --touch-policy'")
    g.add_argument("--touch-focus", choices=["grasps"], default=None,
                   help="with --touch-policy uncertainty: weigh what each move would test by "
                        "its nearness to the contacts of the grasps planned on the completion "
                        "so far (touch where the fingers will close)")
    g.add_argument("--setup", choices=["tabletop", "floating"], default="tabletop",
                   help="tabletop: each object stands on a table in a stable pose, a camera "
                        "0.5-1.2 m away looks down 30-45 deg, grasps into the table are "
                        "infeasible and the lift starts on the table under world gravity; "
                        "floating: the paper's 726 poses 1 m before a level camera, no table "
                        "(default tabletop)")
    g.add_argument("--out", required=True, help="GRASPS.json")
    g.add_argument("--grasps", type=int, default=5,
                   help="best-ranked grasps executed per completion (default 5)")
    g.add_argument("--lifts", type=int, default=3,
                   help="best-ranked executed grasps lifted per completion, at most --grasps; "
                        "lift success gets a Wilson 95%% interval and a paired McNemar test "
                        "against cnn (default 3)")
    g.add_argument("--directions", type=int, default=24,
                   help="approach directions sampled per completion, times 4 spreads and 2 rolls "
                        "(default 24)")
    g.add_argument("--model", action="append", default=[], metavar="METHOD=MODEL.pt",
                   help="plan on a network method completed with these weights instead of the "
                        "shipped ones, e.g. cnn=runs/cnn.pt (repeatable; several files for one "
                        "method run their ensemble, each weighted by an optional @WEIGHT suffix)")
    g.add_argument("--symmetric", action="store_true",
                   help="network methods: average each network over the grid's 8 mirror "
                        "images (the confidence rankings then also weigh their spread)")
    g.add_argument("--free-space", action="store_true",
                   help="hand protocols: carve cnn's surface where each guarded move's hand "
                        "swept before it touched (as 'evaluate --free-space')")
    g.add_argument("--no-lift", action="store_true",
                   help="skip the MuJoCo lift test (Table V's lift success)")
    g.add_argument("--ranking", default=None, metavar="NAME", help=RANKING_HELP)
    g.add_argument("--workers", type=int, default=None,
                   help="processes evaluating objects at once (default: 1 locally, every CPU "
                        "with --engine ray)")
    _add_engine(g, "per-object tasks")
    g.set_defaults(func=_dispatch("grasping.evaluate"))

    g = gsub.add_parser("plan", help="ranked grasps on the completion of your cloud (JSON)")
    g.add_argument("--depth", required=True, help="depth CLOUD of one object, camera frame")
    g.add_argument("--tactile", default=None, help="tactile CLOUD, camera frame")
    g.add_argument("--method", default="cnn",
                   help="completion method: cnn (the paper's), depth-cnn, partial, convex-hull "
                        "or gpis (default cnn)")
    g.add_argument("--camera-pose", default=None, metavar="FILE",
                   help="camera-to-world pose (4x4 text or JSON): report the grasps and the "
                        "mesh in the world frame (default: the camera frame)")
    g.add_argument("--grasps", type=int, default=10,
                   help="best-ranked grasps written (default 10)")
    g.add_argument("--directions", type=int, default=24,
                   help="approach directions sampled, times 4 spreads and 2 rolls (default 24)")
    g.add_argument("--ranking", default=None, metavar="NAME", help=RANKING_HELP)
    g.add_argument("--table", choices=["auto", "none"], default="none",
                   help="auto: the cloud shows the object on its table; fit the support plane "
                        "(RANSAC, as 'complete --scene'), complete the object standing on it "
                        "and drop grasps whose hand would enter the table; none: the cloud is "
                        "the object alone (default)")
    g.add_argument("--out", required=True, help="GRASPS.json")
    g.add_argument("--mesh", default=None, metavar="MESH",
                   help="also write the completion planned on (.ply, .obj, .stl, .off), in "
                        "the grasps' frame")
    g.set_defaults(func=_dispatch("grasping.plan"))


def _add_experiment(sub) -> None:
    """``visuotactile experiment shapes``."""
    p = sub.add_parser("experiment", help="reproduce one of the paper's experiments")
    esub = p.add_subparsers(dest="experiment_command", metavar="NAME")
    esub.required = True
    e = esub.add_parser("shapes", help="Section IV: touch only, depth only, depth and touch "
                                       "on the geometric-shapes set")
    e.add_argument("--out", required=True, help="folder for the dataset, networks and results")
    e.add_argument("--variant", choices=["hypotheses", "continuous"], default="hypotheses",
                   help="the paper's few geometry hypotheses (256 objects), or random sizes")
    e.add_argument("--shapes", type=int, default=None,
                   help="number of objects (default: all 256 hypotheses, or 300 continuous)")
    e.add_argument("--views-per-mesh", type=int, default=20,
                   help="views of each shape in the dataset (default 20)")
    e.add_argument("--steps", type=int, default=6000, help="steps of the depth+tactile network")
    e.add_argument("--single-steps", type=int, default=2000,
                   help="steps of the touch-only and depth-only networks")
    e.add_argument("--lr", type=float, default=1e-3, help="Adam's learning rate (default 1e-3)")
    e.add_argument("--schedule", choices=["constant", "cosine"], default="cosine",
                   help="learning-rate schedule (default cosine)")
    e.add_argument("--modes", nargs="+", choices=["tactile", "depth", "depth+tactile"],
                   default=None, help="train and score only these input modes")
    e.add_argument("--arch", default=None,
                   help="network architecture (default: the project's vtnet)")
    e.add_argument("--width", type=float, default=1.0,
                   help="width factor of the depth+tactile network")
    e.add_argument("--single-width", type=float, default=0.5,
                   help="width factor of the touch-only and depth-only networks")
    e.add_argument("--hparam", type=_hparam, action="append", default=[], metavar="KEY=VALUE",
                   help="another hyper-parameter of every network's architecture, e.g. "
                        "refine=1 (repeatable)")
    e.add_argument("--channels", choices=["merged", "separate", "offsets", "separate+offsets"],
                   default="merged",
                   help="input channel layout of every network (see 'train --channels')")
    e.add_argument("--loss", choices=["bce", "bce+lovasz"], default="bce",
                   help="training loss of every network (see 'train --loss')")
    e.add_argument("--seed", type=int, default=0, help="seed of the data and the networks")
    e.add_argument("--workers", type=int, default=2,
                   help="dataset build worker processes (default 2)")
    e.add_argument("--threads", type=int, default=None, help="CPU threads of torch")
    e.add_argument("--precision", choices=["fp32", "bf16"], default="fp32",
                   help="training arithmetic (see 'train --precision'); scored in float32")
    e.set_defaults(func=_dispatch("experiments.shapes"))


def _add_bag(sub) -> None:
    """``visuotactile bag info``."""
    p = sub.add_parser("bag", help="inspect a ROS recording")
    bsub = p.add_subparsers(dest="bag_command", metavar="ACTION")
    bsub.required = True
    i = bsub.add_parser("info", help="a recording's length and topics (type, messages)")
    i.add_argument("recording", help="ROS 1 .bag, ROS 2 bag folder, .db3 or .mcap")
    i.set_defaults(func=_dispatch("rosbag", "run_info_cli"))


def _add_serve(sub) -> None:
    """``visuotactile serve``."""
    p = sub.add_parser("serve", help="the completion service over HTTP (POST /complete, "
                                     "GET /health, GET /methods)")
    p.add_argument("--host", default="127.0.0.1",
                   help="address to listen on (default 127.0.0.1, this machine only: the "
                        "service has no authentication)")
    p.add_argument("--port", type=int, default=8000, help="port (default 8000)")
    p.add_argument("--workers", type=int, default=1,
                   help="server processes, each with its own networks (default 1)")
    p.add_argument("--threads", type=int, default=2,
                   help="completions computed at once per process (default 2)")
    p.add_argument("--max-body-mb", type=float, default=50.0, metavar="MB",
                   help="largest request body; a bigger one is refused with 413 (default 50)")
    p.add_argument("--max-concurrent", type=int, default=32, metavar="N",
                   help="completions in progress per process; more are refused with 503 "
                        "(default 32)")
    p.add_argument("--batch-window-ms", type=float, default=2.0, metavar="MS",
                   help="network methods, while busy: views arriving within MS of each other "
                        "share one forward pass, up to 8 (default 2; 0: every view alone)")
    p.add_argument("--device", default="auto",
                   help="where the networks run: auto (cuda if present), cpu or cuda")
    p.add_argument("--precision", choices=["fp32", "bf16"], default="fp32",
                   help="the networks' arithmetic (see 'complete --precision')")
    p.set_defaults(func=_dispatch("service"))


def _add_explore(sub) -> None:
    """``visuotactile explore``."""
    p = sub.add_parser("explore", help="active touch on one object: complete, choose the next "
                                       "guarded move, touch, complete again (meshes, figure, page)")
    p.add_argument("--mesh", required=True, help="the object's mesh (metres)")
    p.add_argument("--moves", type=int, default=3, help="guarded moves to make (default 3)")
    p.add_argument("--policy", default="uncertainty",
                   help="random, candidates, uncertainty (default) or oracle (greedy on the "
                        "true Jaccard)")
    p.add_argument("--method", default="cnn", help="completion method (default cnn)")
    p.add_argument("--model", default=None, metavar="MODEL.pt",
                   help="the method's weights instead of the shipped ones")
    p.add_argument("--protocol", choices=["hand", "live"], default="live",
                   help="sensing of the view: exact depth (hand) or Kinect noise (live, default)")
    p.add_argument("--candidates", type=int, default=None,
                   help="candidate moves weighed per touch (default: "
                        "visuotactile.sensing.active.N_CANDIDATES)")
    p.add_argument("--contact-error", type=float, default=0.003, metavar="METRES",
                   help="the hand's contact-localisation error, per axis (default 0.003)")
    p.add_argument("--free-space", action="store_true",
                   help="give each completion the volume the hand swept so far (cnn)")
    p.add_argument("--setup", choices=["floating", "tabletop"], default="floating",
                   help="floating: the paper's view, the object 1 m in front of a level camera "
                        "(default); tabletop: the object standing on a table, a camera looking "
                        "down at it, the moves above the table")
    p.add_argument("--seed", type=int, default=0, help="seed of the view, candidates and errors")
    p.add_argument("--out", required=True, help="folder for the meshes, explore.json, "
                                                "explore.png and explore.html")
    p.set_defaults(func=_dispatch("experiments.explore"))


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="visuotactile",
        description="Visuo-tactile shape completion and grasp planning (ICRA 2019, reimplemented).")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    _add_demo(sub)
    _add_dataset(sub)
    _add_train(sub)
    _add_complete(sub)
    _add_scoring(sub)
    _add_grasp(sub)
    _add_explore(sub)
    _add_experiment(sub)
    _add_bag(sub)
    _add_serve(sub)
    return parser


#: the commands that keep their finished work when interrupted and resume when re-run
RESUMABLE = ("dataset build", "train", "evaluate", "grasp evaluate", "experiment shapes")


def _command_name(args) -> str:
    action = getattr(args, "dataset_command", None) or getattr(args, "grasp_command", None) \
        or getattr(args, "experiment_command", None) or getattr(args, "bag_command", None)
    return f"{args.command} {action}" if action else args.command


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    args.command_line = shlex.join(["visuotactile", *(sys.argv[1:] if argv is None else argv)])
    name = _command_name(args)
    try:
        rc = args.func(args)
    except (InputError, FileNotFoundError, IsADirectoryError, NotADirectoryError) as exc:
        print(f"visuotactile {name}: error: {one_line(exc)}", file=sys.stderr)
        return 2
    except BrokenPipeError:
        # the reader went away (``visuotactile dataset info F | head``): not an error of ours;
        # point stdout at nothing so that the interpreter's final flush is silent too
        import os
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except KeyboardInterrupt:
        again = ("; re-run the same command to resume" if name in RESUMABLE
                 else "; nothing was written")
        print(f"visuotactile {name}: interrupted{again}", file=sys.stderr)
        return 130
    return int(rc or 0)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
