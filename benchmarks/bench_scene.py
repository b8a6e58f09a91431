"""Table-top scenes: does the scene path pick the object, and complete it as well as a clean cut?

Usage::

    python benchmarks/bench_scene.py [--meshes ../shared/ycb] [--split holdout_mesh]
                                     [--scenes 3] [--method cnn] [--noise none|kinect]

For every mesh (by default the 12 YCB meshes the shipped ``cnn`` never saw) it makes
``--scenes`` table-top scenes (:func:`visuotactile.tabletop.table_scene`: the object in a
stable pose among two distractors, the camera 0.5 to 1.2 m away looking down 20 to 60
degrees), and compares

* the scene path, as ``complete --scene`` runs it: the whole depth image, the table removed
  and the object's cluster chosen by :func:`visuotactile.segmentation.segment_scene`,
  completed with the rest of the scene as occluders and the table as the support plane of
  the carved surface (:func:`visuotactile.completion.command.scene_surface_options`);
* the same cluster completed without them (the cloud alone);
* a clean cut: the object's pixels from the renderer's own mask, completed;

by the mesh Jaccard at 80^3 against the true object, and times what the scene adds on top
of ``complete()``: back-projecting the depth image and segmenting it (medians over scenes).  Targets (issue 20): the scene path within
0.02 of the clean cut, the right object in at least 95 % of the scenes, at most 30 ms added.
"""
from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import numpy as np

from visuotactile.completion import complete
from visuotactile.completion.command import NETWORK_METHODS, scene_surface_options
from visuotactile.depth_image import cloud_from_depth_image
from visuotactile.errors import InputError
from visuotactile.metrics import mesh_jaccard
from visuotactile.models.checkpoint import model_split_lookup
from visuotactile.objects.folder import load_mesh_folder
from visuotactile.segmentation import segment_scene
from visuotactile.sensing.noise import KinectNoise
from visuotactile.tabletop import table_scene

ROOT = Path(__file__).resolve().parents[1]


def main(argv=None) -> dict:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--meshes", default=str(ROOT.parent / "shared" / "ycb"))
    p.add_argument("--split", default="holdout_mesh")
    p.add_argument("--scenes", type=int, default=3)
    p.add_argument("--method", default="cnn")
    p.add_argument("--noise", choices=("none", "kinect"), default="none",
                   help="render the scenes with the Kinect noise model")
    args = p.parse_args(argv)
    noise = KinectNoise() if args.noise == "kinect" else None
    lookup = model_split_lookup()
    objects = [(n, m) for n, m in load_mesh_folder(args.meshes, skip_invalid=True)
               if args.split == "all" or lookup.get(n, "unseen_mesh") == args.split]
    rows, seg_s, cloud_s = [], [], []
    for oi, (name, mesh) in enumerate(objects):
        for k in range(args.scenes):
            try:
                s = table_scene(mesh, seed=[oi, k], name=name, noise=noise)
            except InputError as exc:          # an object too small to see from there
                print(f"  {name} scene {k}: {exc}")
                continue
            K = s.camera.image_intrinsics()
            t = time.perf_counter()
            pts, px = cloud_from_depth_image(s.depth, K, return_pixels=True)
            cloud_s.append(time.perf_counter() - t)
            truth_px = s.object_mask[px[:, 0], px[:, 1]]
            truth_cam = s.object_mesh.copy().apply_transform(s.world_to_camera)
            clean = complete(pts[truth_px], None, method=args.method)
            row = {"mesh": name, "scene": k,
                   "clean_j80": float(mesh_jaccard(clean.mesh, truth_cam))}
            t = time.perf_counter()
            try:
                seg = segment_scene(pts, px, s.depth.shape)
            except InputError as exc:
                row.update(picked=False, scene_j80=0.0, error=str(exc))
                rows.append(row)
                continue
            seg_s.append(time.perf_counter() - t)
            picked = (seg.object_mask & truth_px).sum() > 0.5 * seg.object_mask.sum()
            c = complete(seg.object_points, None, method=args.method)
            context = ({"surface_options": scene_surface_options(seg)}
                       if args.method in NETWORK_METHODS else {})
            cs = complete(seg.object_points, None, method=args.method, **context)
            row.update(picked=bool(picked),
                       scene_j80=float(mesh_jaccard(cs.mesh, truth_cam)) if picked else 0.0,
                       cloud_only_j80=float(mesh_jaccard(c.mesh, truth_cam)) if picked else 0.0,
                       recall=float((seg.object_mask & truth_px).sum() / max(truth_px.sum(), 1)))
            rows.append(row)
    picked = [r for r in rows if r["picked"]]
    result = {"n_scenes": len(rows), "picked_rate": len(picked) / max(len(rows), 1),
              "clean_j80": float(np.mean([r["clean_j80"] for r in picked])) if picked else None,
              "scene_j80": float(np.mean([r["scene_j80"] for r in picked])) if picked else None,
              "cloud_only_j80": (float(np.mean([r["cloud_only_j80"] for r in picked]))
                                 if picked else None),
              "segment_ms_median": 1000 * statistics.median(seg_s) if seg_s else None,
              "back_projection_ms_median": 1000 * statistics.median(cloud_s) if cloud_s else None,
              "rows": rows}
    print(f"{len(rows)} scenes of {len(objects)} meshes ({args.noise} depth): the right object in "
          f"{100 * result['picked_rate']:.0f} % (target >= 95 %)")
    if picked:
        print(f"mesh Jaccard 80^3 ({args.method}), on the scenes where it was picked: scene path "
              f"{result['scene_j80']:.3f} (the cluster alone {result['cloud_only_j80']:.3f}), "
              f"clean cut {result['clean_j80']:.3f} (target: within 0.02)")
        added = result["segment_ms_median"] + result["back_projection_ms_median"]
        print(f"added to complete(): back-projection {result['back_projection_ms_median']:.0f} ms "
              f"+ segmentation {result['segment_ms_median']:.0f} ms = {added:.0f} ms median "
              "(target <= 30)")
    return result


if __name__ == "__main__":
    main()
