"""Perfect-grid ceiling under clean/noisy depth with extractor variants."""
import sys, json, time
from pathlib import Path
import numpy as np
from visuotactile.objects.folder import load_mesh_folder
from visuotactile.simulation import protocol_sensing, simulate_views, grid_touches, PROTOCOLS
from visuotactile.completion.surface import carved_surface
from visuotactile.metrics import mesh_jaccard

HERE = Path(__file__).resolve().parent

folder, protocol = sys.argv[1], sys.argv[2]
variants = {
    "default": {},
    "no_depth": "nodepth",
    "no_silhouette": {"silhouette": False},
    "upper_only": "upper_only",
    "smooth_auto": {"depth_smoothing": "auto"},
    "margin4": {"silhouette_margin": 4},
}
noise, touch = PROTOCOLS[protocol]
sensing = protocol_sensing(None, noise, touch, moves=6, contact_error=0.003)
objects = load_mesh_folder(folder, skip_invalid=True)
rows = []
for oi, (name, mesh) in enumerate(objects):
    for view in simulate_views(name, mesh, 3, seed=[0, oi], sensing=sensing):
        obs = view.observation
        prob = view.truth.astype(np.float32)
        touches = grid_touches(view)
        r = {"mesh": name, "view": view.view}
        for label, opt in variants.items():
            if opt == "nodepth":
                m = carved_surface(prob, view.grid, None, touches)
            elif opt == "upper_only":
                m = carved_surface(prob, view.grid, obs.depth, touches, slab=0.0)
            else:
                m = carved_surface(prob, view.grid, obs.depth, touches, **opt)
            r[label] = float(mesh_jaccard(m, view.truth_mesh))
        rows.append(r)
        print(name, view.view, {k: round(v, 3) for k, v in r.items() if k not in ("mesh", "view")}, flush=True)
print("MEAN", {k: round(float(np.mean([r[k] for r in rows])), 4) for k in variants})
json.dump(rows, open(HERE / f"ceiling_{protocol}.json", "w"))
