"""Extractor on jittered clouds: the raster at the camera's pitch (density estimate)."""
import sys, json, pickle
import numpy as np
from scipy.spatial import cKDTree
import visuotactile.completion.surface as S
import visuotactile.completion.carving as C
from visuotactile.metrics import mesh_jaccard

MODE = {"new": False}
_orig = C.depth_image

def camera_pitch(points):
    pts = np.asarray(points, dtype=np.float64)
    ab = pts[:, :2] / pts[:, 2:3]
    sample = ab[:: max(1, len(ab) // 4000)]
    tree = cKDTree(ab)
    d, _ = tree.query(sample, k=9)
    p1 = float(np.median(d[:, 1]))
    p4 = float(np.median(d[:, 4]))
    if p4 <= 1.3 * p1:       # a lattice: the nearest neighbour is the pitch
        return None
    return float(np.sqrt(np.pi / 8) * np.median(d[:, 8]))

def patched(points, pitch=None, pad=2):
    if MODE["new"] and pitch is None:
        pitch = camera_pitch(points)
    return _orig(points, pitch=pitch, pad=pad)
S.depth_image = patched

src, out = sys.argv[1], sys.argv[2]
truth_mode = len(sys.argv) > 3 and sys.argv[3] == "truth"
items = pickle.load(open(src, "rb"))
variants = [("base", False, "auto", 0), ("base_smooth", False, "auto", "auto"),
            ("new_m2", True, "auto", 0), ("new_m1", True, 1.0, 0), ("new_m0", True, 0.0, 0),
            ("new_m1_s1", True, 1.0, 1.0), ("new_m2_s2", True, "auto", "auto"), ("new_m1_s2", True, 1.0, "auto")]
rows = []
for it in items:
    prob = it["truth"].astype(np.float32) if truth_mode else it["prob"]
    r = {"name": it["name"], "view": it["view"]}
    for label, new, m, sm in variants:
        MODE["new"] = new
        mesh = S.carved_surface(prob, it["grid"], it["depth"], it["touches"], silhouette_margin=m,
                                depth_smoothing=sm)
        r[label] = float(mesh_jaccard(mesh, it["truth_mesh"]))
    rows.append(r)
    print(it["name"], it["view"], {k: round(v, 3) for k, v in r.items() if k not in ("name", "view")}, flush=True)
print("MEAN", {l[0]: round(float(np.mean([r[l[0]] for r in rows])), 4) for l in variants})
json.dump(rows, open(out, "w"))
