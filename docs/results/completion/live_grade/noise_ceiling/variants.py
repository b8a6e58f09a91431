"""Extractor variants on fixed probabilities (truth or cached cnn)."""
import sys, json, pickle
import numpy as np
import visuotactile.completion.surface as S
import visuotactile.completion.carving as C
from visuotactile.completion.noise import depth_noise
from visuotactile.metrics import mesh_jaccard

TOL = {"t": 0.0}
_orig = C.observation_bounds

def patched(points, image, width, slab, silhouette=True, occluders=None, margin=0.0):
    t = TOL["t"]
    if t <= 0:
        return _orig(points, image, width, slab, silhouette, occluders, margin)
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    z_obs, seen, inside = image.lookup(p)
    s = p[:, 2] - z_obs
    upper = np.where(seen, C._ramp(s + t, width), 1.0)
    sl = s - t
    lower = np.where(seen & (sl <= slab), np.where(sl <= width, C._ramp(sl, width), 1.0), 0.0)
    if silhouette:
        carve = C._ramp((inside + margin) * image.pitch * p[:, 2], width)
        upper = np.minimum(upper, carve)
    return lower, upper
S.observation_bounds = patched

src, out = sys.argv[1], sys.argv[2]
items = pickle.load(open(src, "rb"))
truth_mode = len(sys.argv) > 3 and sys.argv[3] == "truth"
variants = [("default", 0, 0), ("smooth", 0, "auto"), ("tol1", 1.0, 0), ("tol2", 2.0, 0),
            ("smooth_tol1", 1.0, "auto"), ("smooth_tol0.5", 0.5, "auto"), ("smooth3", 0, 3.0)]
rows = []
for it in items:
    prob = it["truth"].astype(np.float32) if truth_mode else it["prob"]
    sig = depth_noise(it["depth"])
    r = {"name": it["name"], "view": it["view"], "noise": sig}
    for label, k, sm in variants:
        TOL["t"] = k * sig if sig >= 0.0015 else 0.0
        m = S.carved_surface(prob, it["grid"], it["depth"], it["touches"], depth_smoothing=sm)
        r[label] = float(mesh_jaccard(m, it["truth_mesh"]))
    rows.append(r)
    print(it["name"], it["view"], {k: round(v, 3) for k, v in r.items() if k not in ("name", "view")}, flush=True)
print("MEAN", {l: round(float(np.mean([r[l] for r in rows])), 4) for l, _, _ in variants})
json.dump(rows, open(out, "w"))
