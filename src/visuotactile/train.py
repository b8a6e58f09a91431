"""Training a completion network: ``visuotactile train``.

The schedule is the paper's (Watkins-Valls et al. 2019, Sec. III-B, after Varley et al. 2017;
docs/architecture.md, section 4): voxel-wise binary cross-entropy, Adam with default betas at the
architecture's learning rate (the paper's 1e-4 for its own network), batch 32, batches drawn
at random *with replacement* and training counted in steps; every ``eval_every`` steps (the
original's 100-batch "epoch") the network is scored on a fixed sample of each split
(cross-entropy and Jaccard of the output thresholded at 0.5), and the weights with the best
holdout Jaccard are kept: the holdout meshes' when the file has them, else the holdout
views' (else the training views').

``schedule="cosine"`` (not the paper's) lowers the learning rate from ``lr`` to zero over
the run along half a cosine (Loshchilov and Hutter 2017, "SGDR: stochastic gradient descent
with warm restarts", without the restarts): the last steps, taken at a small rate, settle
the output on the boundary voxels that a constant rate keeps flipping. The rate is a
function of the step alone, so a resumed run continues on the same curve.

``init`` (``--init MODEL``) fine-tunes: the run starts from trained weights of the same
network (a shipped one, or a checkpoint) instead of a random initialisation, refusing any
that saw a mesh the data holds out.  Adam starts with empty moment estimates, so its first
steps are about ``lr`` large for every weight whatever the gradient: from the shipped
``cnn`` at a constant 5e-4, ten steps lowered the holdout-mesh Jaccard of the trainer's
sample from 0.772 to 0.672.  ``warmup`` (``--warmup N``) raises the rate linearly from zero
over the first ``N`` steps (Goyal et al. 2017, "Accurate, large minibatch SGD") while the
estimates build up; the schedule runs on from there.  A network with more attention
layers than the weights (``--hparam layers=N``;
:attr:`visuotactile.models.base.CompletionNet.growable_hparams`)
grows from them: the new layers start as identities, so the run starts from the trained
network's own output (:meth:`visuotactile.models.vtnet.VTNet.grow_from`).

``precision="bf16"`` (``--precision bf16``) trains in bfloat16 mixed precision
(:mod:`visuotactile.models.precision`): on a CPU with AVX512-BF16 or AMX ``vtnet`` trains
2.3x (width 1) to 3.1x (width 2) as fast, and on the geometric shapes it learns as well as
float32 (width 0.5, 1000 steps: holdout-mesh Jaccard 0.9347 against 0.9349, every
evaluation within 0.0004).
The loss, the scores, the weights and the optimizer stay float32.

``loss="bce+lovasz"`` (``--loss bce+lovasz``, not the paper's) adds the Lovász hinge, a
surrogate of the Jaccard score itself (:mod:`visuotactile.losses`): on the geometric shapes
(width 0.5, 1000 steps) it lifts the Jaccard of every split by 0.0013 to 0.0019.  The log's
``loss`` column stays the cross-entropy, so runs with either loss read alike.

Files, for ``--out DIR/NAME.pt``:

- ``DIR/NAME.pt``: the best weights (a checkpoint of :mod:`visuotactile.models.checkpoint`);
- ``DIR/NAME.last.pt``: the latest state with optimizer and RNG states; re-running the same
  command resumes from it with the step count and the log intact (raise ``--steps`` to
  train on);
- ``DIR/NAME.log.csv``: one row per split per evaluation: ``step, split, loss, jaccard,
  wall_s, lr`` (``split`` ``train_batches`` is the mean over the training batches since the
  previous row).

Under ``torchrun`` the same command trains data-parallel (``DistributedDataParallel``; gloo
on CPU, NCCL on CUDA): the batch of ``--batch-size`` grids is split over the processes, each
evaluates a share of the evaluation sample, and only rank 0 writes files.

Examples
--------
One process (all cores, or the GPU when there is one)::

    visuotactile train --data views.h5 --inputs depth+tactile --out runs/cnn.pt

Two processes on this machine; on several machines give torchrun ``--nnodes`` and a
rendezvous address as usual (the resume file is read by rank 0 and sent to the others)::

    torchrun --standalone --nproc_per_node 2 -m visuotactile.cli train \
        --data views.h5 --inputs depth+tactile --out runs/cnn.pt
"""
from __future__ import annotations

import csv
import io
import math
import os
import sys
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import torch
import torch.distributed as dist
import torch.nn.functional as F
from torch.utils.data import DataLoader, Sampler, Subset

from .dataset.format import SPLITS, mesh_names_by_split
from .errors import InputError
from .io import check_outputs
from .resume import check_key
from .losses import check_loss, training_loss
from .models import ARCHITECTURES, DEFAULT_ARCH, build_model, in_channels
from .models.checkpoint import GRID_CONVENTION, load_checkpoint, load_model, save_checkpoint
from .models.inputs import check_input_spec
from .models.precision import autocast, check_precision, memory_format

__all__ = ["train", "run_cli", "TrainConfig", "TrainResult", "SPLITS", "LOG_COLUMNS", "run_paths"]

#: learning-rate schedules: the paper's constant rate, or half a cosine down to zero
SCHEDULES = ("constant", "cosine")
LOG_COLUMNS = ("step", "split", "loss", "jaccard", "wall_s", "lr")
#: the original's "epoch": 100 random batches between evaluations
DEFAULT_EVAL_EVERY = 100
#: batches of each split scored per evaluation (the original's 10)
DEFAULT_EVAL_BATCHES = 10
#: training views read to initialise a network's output prior (``init_output_prior``)
PRIOR_SAMPLE = 256
#: also write the resume file this often, so a killed run loses at most this much work
RESUME_SAVE_SECONDS = 600.0


@dataclass
class TrainResult:
    """What a training run produced.

    Attributes
    ----------
    model : CompletionNet
        The network after the last step (this process's replica; the best weights are in
        ``out``).
    step : int
        Steps done.
    best_step : int
        Step of the best holdout Jaccard.
    best_metrics : dict
        ``{split: {"loss": ..., "jaccard": ...}}`` at ``best_step``.
    out, last, log : Path
        The best weights, the resume file and the CSV log.
    """

    model: torch.nn.Module
    step: int
    best_step: int
    best_metrics: dict = field(default_factory=dict)
    out: Path | None = None
    last: Path | None = None
    log: Path | None = None


def run_paths(out) -> tuple[Path, Path, Path]:
    """The best-weights, resume and log paths of a run writing ``out``."""
    out = Path(out)
    suffix = out.suffix or ".pt"
    return out, out.with_name(f"{out.stem}.last{suffix}"), out.with_name(f"{out.stem}.log.csv")


# ----------------------------------------------------------------------------- data
class _StepBatches(Sampler):
    """Index batches for steps ``start + 1 .. steps``, drawn with replacement.

    The batch of step ``s`` on rank ``r`` comes from ``numpy.random.default_rng((seed, r,
    s))``: it depends on nothing but those three numbers, so a resumed run draws exactly the
    batches the uninterrupted run would have, with no sampler state to save.
    """

    def __len__(self):
        return self.steps - self.start

    def __init__(self, n: int, batch: int, seed: int, rank: int, start: int, steps: int,
                 keyed: bool = False):
        self.n, self.batch, self.seed, self.rank = n, batch, seed, rank
        self.start, self.steps, self.keyed = start, steps, keyed

    def __iter__(self):
        for step in range(self.start + 1, self.steps + 1):
            rng = np.random.default_rng((self.seed, self.rank, step))
            idx = rng.integers(0, self.n, size=self.batch).tolist()
            if self.keyed:
                # (index, step, rank, slot): a dataset that augments draws from this key, so
                # its draws depend on neither DataLoader workers nor resumes
                idx = [(i, step, self.rank, slot) for slot, i in enumerate(idx)]
            yield idx


def _open_splits(data, inputs: str, channels: str, touch_augment: bool, seed: int,
                 mirror_augment: bool = False, touch_drop: float = 0.0) -> dict:
    """``{split: Dataset}`` of the non-empty splits of a triplet file or a given mapping."""
    if isinstance(data, (str, os.PathLike)):
        path = Path(data)
        if not path.is_file():
            raise InputError(f"dataset {path} does not exist; build one with "
                             "'visuotactile dataset build ... --out FILE.h5'")
        from .training_set import TripletDataset

        sets = {s: TripletDataset(path, s, inputs=inputs, channels=channels,
                                  touch_augment=touch_augment and s == "train",
                                  mirror_augment=mirror_augment and s == "train", seed=seed,
                                  touch_drop=touch_drop if s == "train" else 0.0)
                for s in SPLITS}
        grid = sets["train"].config.get("grid", GRID_CONVENTION)
        if grid != GRID_CONVENTION:
            raise InputError(f"{path} was built on grid convention {grid}; the networks here "
                             f"read {GRID_CONVENTION} (docs/architecture.md, section 2)")
    else:
        sets = dict(data)
        unknown = set(sets) - set(SPLITS)
        if unknown:
            raise InputError(f"unknown split(s) {sorted(unknown)}; expected {', '.join(SPLITS)}")
    sets = {s: d for s, d in sets.items() if len(d) > 0}
    if "train" not in sets:
        raise InputError("the dataset has no training views; need at least one in split 'train'")
    return sets


def _eval_sample(n: int, size: int, seed: int, split_index: int) -> np.ndarray:
    # A fixed sample per split, the same at every evaluation, so that successive scores (and
    # the choice of the best checkpoint) differ by the network only, not by the draw.
    rng = np.random.default_rng((seed, 1 << 16, split_index))
    return np.sort(rng.choice(n, size=min(n, size), replace=False))


def _mean_occupancy(ds, seed: int, size: int = PRIOR_SAMPLE) -> torch.Tensor:
    """Per-voxel occupancy fraction of the targets of a seeded sample of ``ds``."""
    idx = _eval_sample(len(ds), size, seed, len(SPLITS))
    return torch.stack([torch.as_tensor(ds[int(i)][1], dtype=torch.float32) for i in idx]).mean(0)


# ----------------------------------------------------------------------------- metrics
def _batch_scores(logits: torch.Tensor, target: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Per-grid mean cross-entropy and Jaccard at 0.5 (empty vs empty counts as 1).

    Computed here, batched on the training device, rather than through
    :mod:`visuotactile.metrics`, which scores one numpy grid at a time.
    """
    bce = F.binary_cross_entropy_with_logits(logits, target, reduction="none").flatten(1).mean(1)
    pred, truth = (logits > 0).flatten(1), (target > 0.5).flatten(1)
    inter = (pred & truth).sum(1).double()
    union = (pred | truth).sum(1).double()
    jac = torch.where(union > 0, inter / union.clamp(min=1), torch.ones_like(union))
    return bce.double(), jac


def _allreduce(values: torch.Tensor, world: int) -> torch.Tensor:
    if world > 1:
        values = values.clone()
        dist.all_reduce(values)
    return values


@torch.no_grad()
def _evaluate(net, loader, device, world: int, precision: str = "fp32") -> dict:
    net.eval()
    sums = torch.zeros(3, dtype=torch.float64, device=device)
    fmt = memory_format(precision, device)
    for x, y in loader:
        with autocast(precision, device):
            logits = net(x.to(device).contiguous(memory_format=fmt))
        bce, jac = _batch_scores(logits.float(), y.to(device))
        sums += torch.stack([bce.sum(), jac.sum(), torch.tensor(float(len(bce)), device=device,
                                                              dtype=torch.float64)])
    net.train()
    loss, jac, n = _allreduce(sums, world).tolist()
    return {"loss": loss / max(n, 1), "jaccard": jac / max(n, 1)}


# ----------------------------------------------------------------------------- distributed
def _distributed_env() -> tuple[int, int, int]:
    """(rank, world size, local rank) from torchrun's environment, or (0, 1, 0)."""
    world = int(os.environ.get("WORLD_SIZE", "1"))
    if world <= 1:
        return 0, 1, 0
    return int(os.environ["RANK"]), world, int(os.environ.get("LOCAL_RANK", "0"))


def _pick_device(device, local_rank: int) -> torch.device:
    from .models.device import resolve_device

    dev = resolve_device(device)
    if dev.type == "cuda":
        if dev.index is None:
            # one GPU a process under torchrun: the local rank picks it
            dev = torch.device("cuda", local_rank % torch.cuda.device_count())
        torch.cuda.set_device(dev)
    return dev


def _sync_buffers(net, world: int) -> None:
    # DDP broadcasts rank 0's buffers (batch-norm running statistics) at each forward, but
    # the forward then updates them from the local batch; evaluation and saving use rank 0's.
    if world > 1:
        for b in net.buffers():
            dist.broadcast(b, 0)


def _broadcast(obj, rank: int, world: int):
    if world == 1:
        return obj
    box = [obj if rank == 0 else None]
    dist.broadcast_object_list(box, src=0)
    return box[0]


# ----------------------------------------------------------------------------- log
def _read_log(path: Path, upto: int) -> list[dict]:
    """Rows of an existing log with ``step <= upto`` (later rows belong to lost work)."""
    if not path.is_file():
        return []
    rows = []
    with open(path, newline="") as fh:
        for row in csv.DictReader(fh):
            try:
                if int(row["step"]) <= upto:
                    rows.append(row)
            except (KeyError, TypeError, ValueError):  # a torn last line
                continue
    return rows


def _write_log(path: Path, rows: list[dict]) -> None:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=LOG_COLUMNS, lineterminator="\n")
    w.writeheader()
    w.writerows({k: r[k] for k in LOG_COLUMNS} for r in rows)
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(buf.getvalue())
    os.replace(tmp, path)


def _log_rows(step: int, metrics: dict, wall: float, lr: float) -> list[dict]:
    return [{"step": step, "split": split, "loss": f"{m['loss']:.6f}",
             "jaccard": f"{m['jaccard']:.6f}", "wall_s": f"{wall:.1f}", "lr": f"{lr:g}"}
            for split, m in metrics.items()]


def _append_log(path: Path, rows: list[dict]) -> None:
    with open(path, "a", newline="") as fh:
        csv.DictWriter(fh, fieldnames=LOG_COLUMNS, lineterminator="\n").writerows(rows)
        fh.flush()


# ----------------------------------------------------------------------------- train
@dataclass(frozen=True)
class TrainConfig:
    """Everything that decides what a run learns, checked; its :meth:`key` is the resume key.

    The fields are those of :func:`train` (see there); ``arch``, ``steps``, ``lr`` and
    ``eval_every`` are filled with the architecture's defaults by :meth:`resolved`.
    """

    inputs: str = "depth+tactile"
    channels: str = "merged"
    arch: str | None = None
    hparams: dict = field(default_factory=dict)
    steps: int | None = None
    batch_size: int = 32
    lr: float | None = None
    schedule: str = "constant"
    eval_every: int | None = None
    eval_batches: int = DEFAULT_EVAL_BATCHES
    touch_augment: bool = False
    mirror_augment: bool = False
    touch_drop: float = 0.0
    loss: str = "bce"
    seed: int = 0
    precision: str = "fp32"
    init: str | None = None
    warmup: int = 0

    def resolved(self) -> "TrainConfig":
        """The configuration with its defaults filled in and every value checked."""
        check_input_spec(self.inputs, self.channels)
        arch = self.arch or DEFAULT_ARCH
        if arch not in ARCHITECTURES:
            raise InputError(f"unknown architecture {arch!r}; expected one of "
                             f"{', '.join(sorted(ARCHITECTURES))}")
        spec = ARCHITECTURES[arch]
        cfg = replace(self, arch=arch, hparams=dict(self.hparams or {}),
                      steps=spec.default_steps if self.steps is None else int(self.steps),
                      lr=spec.default_lr if self.lr is None else float(self.lr),
                      eval_every=DEFAULT_EVAL_EVERY if self.eval_every is None
                      else int(self.eval_every))
        for name, v in (("steps", cfg.steps), ("batch size", cfg.batch_size),
                        ("eval_every", cfg.eval_every), ("eval_batches", cfg.eval_batches)):
            if v < 1:
                raise InputError(f"{name} must be a positive integer; got {v}")
        if not (cfg.lr > 0 and math.isfinite(cfg.lr)):
            raise InputError(f"learning rate must be a positive number; got {cfg.lr}")
        if cfg.schedule not in SCHEDULES:
            raise InputError(f"unknown learning-rate schedule {cfg.schedule!r}; expected one "
                             f"of {', '.join(SCHEDULES)}")
        check_loss(cfg.loss)
        if not 0 <= cfg.warmup < cfg.steps:
            raise InputError(f"warmup must be a whole number of steps from 0 to below steps "
                             f"({cfg.steps}); got {cfg.warmup}")
        if not 0.0 <= cfg.touch_drop <= 1.0:
            raise InputError(f"touch_drop must be a probability in [0, 1]; got {cfg.touch_drop}")
        return cfg

    def key(self, net_hparams: dict, split_sizes: dict) -> dict:
        """What a resumed run must share with the one it continues (``steps`` may grow).

        Settings added after runs were first written enter the key only away from their
        default, so the runs of before they existed stay resumable.
        """
        key = {"arch": self.arch, "hparams": net_hparams, "inputs": self.inputs,
               "channels": self.channels, "batch_size": self.batch_size, "lr": self.lr,
               "seed": self.seed, "touch_augment": self.touch_augment,
               "split_sizes": split_sizes}
        added = {"schedule": ("constant", self.schedule),
                 "mirror_augment": (False, self.mirror_augment),
                 "precision": ("fp32", self.precision), "loss": ("bce", self.loss),
                 "touch_drop": (0.0, self.touch_drop), "init": (None, self.init),
                 "warmup": (0, self.warmup)}
        for name, (default, value) in added.items():
            if value != default:
                key[name] = value
        return key


def train(data, out, *, inputs: str = "depth+tactile", channels: str = "merged",
          arch: str | None = None, hparams: dict | None = None, steps: int | None = None,
          batch_size: int = 32, lr: float | None = None, schedule: str = "constant",
          eval_every: int | None = None,
          eval_batches: int = DEFAULT_EVAL_BATCHES, touch_augment: bool = False,
          mirror_augment: bool = False, touch_drop: float = 0.0, loss: str = "bce", seed: int = 0,
          device=None, threads: int | None = None, workers: int | None = None,
          precision: str = "fp32", init=None, warmup: int = 0, progress: bool | None = None,
          log=None) -> TrainResult:
    """Train a completion network, resuming an interrupted run of the same configuration.

    Parameters
    ----------
    data : str, Path or mapping
        A triplet file (``visuotactile dataset build``), or ``{split: Dataset}`` with
        ``"train"`` and optionally ``"holdout_view"``, ``"holdout_mesh"``; items are
        ``(x [C, 40, 40, 40], y [40, 40, 40])`` float32 tensors.
    out : str or Path
        Where the best weights go; the resume file and the log go beside it
        (:func:`run_paths`).
    inputs : {"depth", "tactile", "depth+tactile"}
    channels : {"merged", "separate"}
    arch : str, optional
        A key of :data:`visuotactile.models.ARCHITECTURES` (default: ``vtnet``).
    hparams : dict, optional
        The architecture's keyword arguments (e.g. ``{"width": 0.5}``).
    steps : int, optional
        Optimizer steps in all (default: the architecture's ``default_steps``).
    batch_size : int
        The paper's 32 by default; under torchrun the batch is split over the processes and
        must divide evenly.
    lr : float, optional
        Adam's learning rate (default: the architecture's ``default_lr``: the paper's 1e-4
        for ``varley2017``, 1e-3 for ``vtnet``).
    schedule : {"constant", "cosine"}
        The paper's constant rate, or a cosine decay to zero at ``steps`` (module
        docstring). Raising ``steps`` on resuming a cosine run stretches the curve from
        the step reached.
    eval_every : int, optional
        Steps between evaluations (default 100, the original's epoch).
    eval_batches : int
        Batches of each split in the fixed evaluation sample.
    touch_augment : bool
        Draw fresh touches for the training views at every access (triplet files only): new
        Algorithm 1 touches, or a random subset of a view's recorded guarded moves.
    touch_drop : float
        With ``touch_augment``, the probability that a training view has no touch at all.
    mirror_augment : bool
        Map every training view by a random one of the grid's eight mirror symmetries at
        every access (triplet files only; :mod:`visuotactile.models.symmetry`).
    loss : {"bce", "bce+lovasz"}
        The paper's voxel-wise cross-entropy, or that plus the Lovász hinge, a surrogate of
        the Jaccard score itself (:mod:`visuotactile.losses`).
    seed : int
        Seeds the initialisation, the batches and the evaluation sample.
    device : str, optional
        Default ``cuda`` when present, else ``cpu``.
    threads : int, optional
        CPU threads per process (default: the usable cores divided among this machine's
        processes).
    workers : int, optional
        DataLoader worker processes (default 0 on CPU, where they would take cores from the
        network, and 2 on CUDA).
    precision : {"fp32", "bf16"}
        ``"bf16"``: bfloat16 mixed precision (:mod:`visuotactile.models.precision`), about
        twice as fast on a CPU with AVX512-BF16 or AMX; weights, optimizer and loss stay
        float32. Refused on a device without fast bfloat16.
    init : str or Path, optional
        Start from these weights instead of a random initialisation: a shipped name
        (``"cnn"``, ``"depth-cnn"``) or a checkpoint of ``visuotactile train``, of the same
        architecture, hyper-parameters, inputs and channels (fine-tuning; the learning-rate
        schedule starts afresh).  Refused if the weights were trained on a mesh this
        dataset holds out, which would leak the holdout into training.
    progress : bool, optional
        Show a progress bar (default: when stderr is a terminal).
    log : callable, optional
        Called with one-line messages (default: print to stderr on rank 0).

    Returns
    -------
    TrainResult
    """
    cfg = TrainConfig(inputs=inputs, channels=channels, arch=arch, hparams=dict(hparams or {}),
                      steps=steps, batch_size=batch_size, lr=lr, schedule=schedule,
                      eval_every=eval_every, eval_batches=eval_batches,
                      touch_augment=touch_augment, mirror_augment=mirror_augment,
                      touch_drop=touch_drop, loss=loss, seed=seed, precision=precision,
                      init=None if init is None else str(init),
                      warmup=int(warmup)).resolved()
    best_path, last_path, log_path = run_paths(out)
    # every file the run writes, checked before any work: a folder, the dataset itself or
    # one output on top of another would be found out only when the first save fails
    check_outputs({"out": best_path, "its resume file": last_path, "its log": log_path},
                  {"data": data if isinstance(data, (str, os.PathLike)) else None})

    rank, world, local_rank = _distributed_env()
    if cfg.batch_size % world:
        raise InputError(f"batch size {cfg.batch_size} does not split evenly over {world} "
                         "processes")
    dev = _pick_device(device, local_rank)
    check_precision(cfg.precision, dev)
    own_group = world > 1 and not dist.is_initialized()
    if own_group:
        dist.init_process_group("nccl" if dev.type == "cuda" else "gloo")
    if log is None:
        def log(msg):
            if rank == 0:
                print(f"visuotactile train: {msg}", file=sys.stderr, flush=True)
    if threads is None and dev.type == "cpu":
        local_world = int(os.environ.get("LOCAL_WORLD_SIZE", "1"))
        cores = (len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity")
                 else os.cpu_count() or 1)
        threads = max(1, cores // local_world)
    if threads is not None:
        if threads < 1:
            raise InputError(f"threads must be a positive integer; got {threads}")
        torch.set_num_threads(int(threads))
    workers = (0 if dev.type == "cpu" else 2) if workers is None else int(workers)

    try:
        return _train(data, Path(out), cfg, _Run(dev, workers, progress, log, rank, world))
    finally:
        if own_group:
            dist.destroy_process_group()


@dataclass
class _Run:
    # where and how a run executes: nothing here changes what it learns
    dev: torch.device
    workers: int
    progress: bool | None
    log: object
    rank: int
    world: int


def _lr_at(step: int, steps: int, lr: float, schedule: str, warmup: int = 0) -> float:
    """Learning rate for optimizer step ``step`` (1-based) of ``steps``."""
    ramp = min(1.0, step / warmup) if warmup > 0 else 1.0
    if schedule == "constant":
        return ramp * lr
    return ramp * 0.5 * lr * (1.0 + math.cos(math.pi * (step - 1) / steps))


def _setup(data, cfg: TrainConfig, run: _Run):
    """The splits, the holdout split that picks the best weights, the network, Adam."""
    sets = _open_splits(data, cfg.inputs, cfg.channels, cfg.touch_augment, cfg.seed,
                        cfg.mirror_augment, cfg.touch_drop)
    holdout = next((s for s in ("holdout_mesh", "holdout_view") if s in sets), "train")
    if holdout == "train":
        run.log("no holdout split: the best checkpoint is chosen on the training views")
    torch.manual_seed(cfg.seed)
    net = build_model(cfg.arch, in_channels(cfg.channels), **cfg.hparams)
    net.set_input_spec(cfg.inputs, cfg.channels)
    net.to(run.dev, memory_format=memory_format(cfg.precision, run.dev))
    opt = torch.optim.Adam(net.parameters(), lr=cfg.lr, betas=(0.9, 0.999), eps=1e-8)
    return sets, holdout, net, opt


def _resume(last_path: Path, net, opt, key: dict, run: _Run):
    """Restore an interrupted run of the same key: ``(start, wall_s, best)`` or None."""
    # rank 0 reads the file and hands it to the others, who may not see it
    state = None
    if run.rank == 0 and last_path.is_file():
        try:
            state = load_checkpoint(last_path)
            old = state.get("meta", {}).get("config")
            if isinstance(old, dict) and isinstance(old.get("hparams"), dict):
                # a hyper-parameter added since the run began is recorded as the value that
                # rebuilds the network it trained (models.registry.rebuild_model)
                old = {**old, "hparams": {**type(net).added_hparams, **old["hparams"]}}
            if "training" not in state:
                raise InputError(f"{last_path} is a checkpoint without a training state; "
                                 "it cannot be resumed: delete it or choose another --out")
            check_key(last_path, old, key, "run")
        except InputError as exc:
            state = exc  # raised on every rank below, so none waits for the others forever
    state = _broadcast(state, run.rank, run.world)
    if isinstance(state, InputError):
        raise state
    if state is None:
        return None
    net.load_state_dict(state["state_dict"])
    tr = state["training"]
    opt.load_state_dict(tr["optimizer"])
    torch.set_rng_state(tr["rng_cpu"])
    if run.dev.type == "cuda" and tr.get("rng_cuda") is not None:
        torch.cuda.set_rng_state(tr["rng_cuda"])
    return int(tr["step"]), float(tr["wall_s"]), dict(tr["best"])


def _loaders(sets: dict, cfg: TrainConfig, run: _Run, start: int):
    """The training batches of steps ``start + 1 ..`` and the fixed evaluation samples."""
    per_rank = cfg.batch_size // run.world
    pin = run.dev.type == "cuda"
    keyed = getattr(sets["train"], "keyed_items", False)
    train_loader = DataLoader(sets["train"],
                              batch_sampler=_StepBatches(len(sets["train"]), per_rank, cfg.seed,
                                                         run.rank, start, cfg.steps, keyed=keyed),
                              num_workers=run.workers, pin_memory=pin)
    eval_loaders = {}
    for split, ds in sets.items():
        idx = _eval_sample(len(ds), cfg.eval_batches * cfg.batch_size, cfg.seed,
                           SPLITS.index(split))
        eval_loaders[split] = DataLoader(Subset(ds, idx[run.rank::run.world].tolist()),
                                         batch_size=per_rank, num_workers=run.workers,
                                         pin_memory=pin)
    return train_loader, eval_loaders


class _Checkpoints:
    """Writes the best weights, the resume file and the log of a run (on rank 0 only)."""

    def __init__(self, out: Path, data, key: dict, holdout: str, run: _Run):
        self.best_path, self.last_path, self.log_path = run_paths(out)
        self.key, self.holdout, self.run = key, holdout, run
        from_file = isinstance(data, (str, os.PathLike))
        self.data = str(data) if from_file else None
        self.mesh_splits = mesh_names_by_split(data) if from_file else None
        self.last_save = time.perf_counter()

    def meta(self, step: int, metrics: dict) -> dict:
        return {"step": step, "metrics": metrics, "config": self.key, "holdout": self.holdout,
                "world_size": self.run.world, "data": self.data,
                "mesh_splits": self.mesh_splits}

    def start_log(self, start: int, resumed: bool) -> None:
        if self.run.rank == 0:
            self.best_path.parent.mkdir(parents=True, exist_ok=True)
            _write_log(self.log_path, _read_log(self.log_path, start) if resumed else [])

    def evaluated(self, net, step, metrics, wall, lr_now, improved, training) -> None:
        if self.run.rank == 0:
            _append_log(self.log_path, _log_rows(step, metrics, wall, lr_now))
            if improved:
                save_checkpoint(self.best_path, net, self.meta(step, metrics))
            save_checkpoint(self.last_path, net, self.meta(step, metrics), training=training)
        self.last_save = time.perf_counter()

    def due(self) -> bool:
        return time.perf_counter() - self.last_save > RESUME_SAVE_SECONDS

    def resume_point(self, net, step, training) -> None:
        # only between evaluations: nothing else is in flight, so the state is whole
        if self.run.rank == 0:
            save_checkpoint(self.last_path, net, self.meta(step, {}), training=training)
        self.last_save = time.perf_counter()


def _train(data, out: Path, cfg: TrainConfig, run: _Run) -> TrainResult:
    sets, holdout, net, opt = _setup(data, cfg, run)
    key = cfg.key(net.hparams, {s: len(d) for s, d in sets.items()})
    ckpt = _Checkpoints(out, data, key, holdout, run)
    if cfg.init is not None and ckpt.mesh_splits is not None:
        # a fine-tuned network has seen its starting weights' training meshes too: its
        # record says so, resumed or not, so that fine-tuning from it checks them as well
        ckpt.mesh_splits = _with_seen(ckpt.mesh_splits, cfg.init)
    resumed = _resume(ckpt.last_path, net, opt, key, run)
    start, wall0, best = 0, 0.0, {"step": 0, "jaccard": -math.inf, "metrics": {}}
    if resumed is not None:
        start, wall0, best = resumed
        run.log(f"resuming from {ckpt.last_path} at step {start} of {cfg.steps}")
    elif cfg.init is not None:
        _load_initial(net, cfg, ckpt.mesh_splits, run)
    else:
        net.init_output_prior(_mean_occupancy(sets["train"], cfg.seed).to(run.dev))
    ckpt.start_log(start, resumed is not None)
    result = dict(out=ckpt.best_path, last=ckpt.last_path, log=ckpt.log_path)
    if start >= cfg.steps:
        run.log(f"{ckpt.last_path} is already at step {start} (asked for {cfg.steps}); "
                "nothing to do")
        return TrainResult(net, start, best["step"], best["metrics"], **result)
    step, best = _loop(net, opt, sets, cfg, run, ckpt, start, wall0, best)
    return TrainResult(net, step, best["step"], best["metrics"], **result)


def _with_seen(mesh_splits: dict, init) -> dict:
    """``mesh_splits`` with the training meshes of the weights ``init`` added to its own."""
    meta = load_model(init, device="cpu").checkpoint_meta
    seen = (meta.get("mesh_splits") or {}).get("train_mesh", [])
    out = {k: list(v) for k, v in mesh_splits.items()}
    out["train_mesh"] = sorted(set(out.get("train_mesh", [])) | set(seen))
    return out


def _load_initial(net, cfg: TrainConfig, mesh_splits: dict | None, run: _Run) -> None:
    """Copy the weights of ``cfg.init`` into ``net``, after checking that they fit it and
    saw none of the data's holdout meshes."""
    init = load_model(cfg.init, device="cpu")
    # a larger network of the same kind grows from the weights (CompletionNet.grow_from):
    # hyper-parameters it can grow may differ, the others must match
    growable = set(net.growable_hparams) if type(init) is type(net) else set()

    def fixed(hparams):
        return {k: v for k, v in hparams.items() if k not in growable}

    pairs = {"architecture": (type(init).__name__, type(net).__name__),
             "hyper-parameters": (fixed(init.hparams), fixed(net.hparams)),
             "inputs": (init.input_mode, cfg.inputs), "channels": (init.channels, cfg.channels)}
    differ = [f"{k} ({theirs} against {mine})" for k, (theirs, mine) in pairs.items()
              if theirs != mine]
    if differ:
        raise InputError(f"--init {cfg.init}: its network differs from this run's in "
                         f"{'; '.join(differ)}; give the same --arch, --width, --inputs and "
                         "--channels")
    # only the holdout meshes must be unseen: a mesh held out by its views is trained on
    seen = set((init.checkpoint_meta.get("mesh_splits") or {}).get("train_mesh", []))
    leaked = sorted(seen & set((mesh_splits or {}).get("holdout_mesh", [])))
    if leaked:
        raise InputError(f"--init {cfg.init} was trained on {len(leaked)} mesh(es) this dataset "
                         f"holds out ({', '.join(leaked[:4])}{' ...' if len(leaked) > 4 else ''}); "
                         "fine-tuning from it would leak them into training")
    if init.hparams == net.hparams:
        net.load_state_dict(init.state_dict())
        grown = ""
    else:
        grown = f", grown: {', '.join(net.grow_from(init))}"
    run.log(f"initialised from {cfg.init} (its step {init.checkpoint_meta.get('step')}{grown})")


def _loop(net, opt, sets, cfg: TrainConfig, run: _Run, ckpt: _Checkpoints, start: int,
          wall0: float, best: dict):
    """Steps ``start + 1 .. cfg.steps``: optimise, evaluate, checkpoint."""
    from tqdm.auto import tqdm

    dev, fmt = run.dev, memory_format(cfg.precision, run.dev)
    pin = dev.type == "cuda"
    train_loader, eval_loaders = _loaders(sets, cfg, run, start)
    model = net
    if run.world > 1:
        from torch.nn.parallel import DistributedDataParallel

        model = DistributedDataParallel(net, device_ids=[dev.index] if dev.type == "cuda" else None)
    t0 = time.perf_counter()

    def training_state(step):
        return {"step": step, "wall_s": wall0 + time.perf_counter() - t0, "best": best,
                "optimizer": opt.state_dict(), "rng_cpu": torch.get_rng_state(),
                "rng_cuda": torch.cuda.get_rng_state() if dev.type == "cuda" else None}

    bar = tqdm(total=cfg.steps, initial=start, unit="step", desc="train", dynamic_ncols=True,
               disable=(run.rank != 0) or (None if run.progress is None else not run.progress))
    run_sums = torch.zeros(3, dtype=torch.float64, device=dev)
    step = start
    net.train()
    try:
        for step, (x, y) in enumerate(train_loader, start=start + 1):
            x = x.to(dev, non_blocking=pin).contiguous(memory_format=fmt)
            y = y.to(dev, non_blocking=pin)
            if step == start + 1 and x.shape[1] != net.in_channels:
                raise InputError(f"the dataset gives {x.shape[1]} input channel(s); "
                                 f"channels={cfg.channels!r} needs {net.in_channels}")
            for group in opt.param_groups:
                group["lr"] = _lr_at(step, cfg.steps, cfg.lr, cfg.schedule, cfg.warmup)
            with autocast(cfg.precision, dev):
                logits = model(x)
            logits = logits.float()  # the loss and the scores in float32 whatever the precision
            objective = training_loss(cfg.loss, logits, y)
            opt.zero_grad(set_to_none=True)
            objective.backward()
            opt.step()
            with torch.no_grad():
                bce, jac = _batch_scores(logits.detach(), y)
                run_sums += torch.stack([bce.sum(), jac.sum(),
                                         torch.tensor(float(len(bce)), dtype=torch.float64,
                                                      device=dev)])
            bar.update(1)

            if step % cfg.eval_every == 0 or step == cfg.steps:
                _sync_buffers(net, run.world)
                wall = wall0 + time.perf_counter() - t0
                lr_now = opt.param_groups[0]["lr"]
                l_sum, j_sum, n = _allreduce(run_sums, run.world).tolist()
                run_sums.zero_()
                metrics = {"train_batches": {"loss": l_sum / n, "jaccard": j_sum / n}}
                for split, loader in eval_loaders.items():
                    metrics[split] = _evaluate(net, loader, dev, run.world, cfg.precision)
                holdout = ckpt.holdout
                improved = metrics[holdout]["jaccard"] > best["jaccard"]
                if improved:
                    best = {"step": step, "jaccard": metrics[holdout]["jaccard"],
                            "metrics": metrics}
                ckpt.evaluated(net, step, metrics, wall, lr_now, improved, training_state(step))
                bar.set_postfix(loss=f"{metrics['train_batches']['loss']:.4f}",
                                **{f"J_{holdout}": f"{metrics[holdout]['jaccard']:.3f}"})
                run.log(f"step {step}: " + ", ".join(
                    f"{s} J={m['jaccard']:.3f} loss={m['loss']:.4f}" for s, m in metrics.items()))
            elif ckpt.due():
                _sync_buffers(net, run.world)
                ckpt.resume_point(net, step, training_state(step))
    finally:
        bar.close()
    return step, best


def run_cli(args) -> int:
    """``visuotactile train`` (flags in :mod:`visuotactile.cli`)."""
    hparams = dict(getattr(args, "hparam", None) or [])
    if args.width is not None:
        hparams["width"] = args.width
    result = train(args.data, args.out, inputs=args.inputs, channels=args.channels,
                   arch=args.arch, hparams=hparams, steps=args.steps, batch_size=args.batch_size,
                   lr=args.lr, schedule=getattr(args, "schedule", "constant"),
                   eval_every=args.eval_every,
                   touch_augment=getattr(args, "touch_augment", False),
                   mirror_augment=getattr(args, "mirror_augment", False),
                   touch_drop=getattr(args, "touch_drop", 0.0),
                   loss=getattr(args, "loss", "bce"), seed=args.seed,
                   device=args.device, threads=args.threads,
                   precision=getattr(args, "precision", "fp32"),
                   init=getattr(args, "init", None), warmup=getattr(args, "warmup", 0))
    if _distributed_env()[0] == 0:
        m = result.best_metrics
        score = ", ".join(f"{s} {v['jaccard']:.3f}" for s, v in m.items() if s != "train_batches")
        print(f"best weights (step {result.best_step}; Jaccard {score}): {result.out}")
        print(f"log: {result.log}; resume file: {result.last}")
    return 0
