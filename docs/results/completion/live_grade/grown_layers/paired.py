"""Paired per-view comparison of two evaluate JSONs (method cnn): ``python paired.py BEFORE.json AFTER.json``."""
import sys
import numpy as np
from scipy.stats import wilcoxon
from visuotactile.io import read_json
a, b = read_json(sys.argv[1]), read_json(sys.argv[2])
def rows(r):
    return {(c["mesh"], c["view"]): c for c in r["cases"] if c["method"] == "cnn" and c.get("moves") in (None, 6)}
ra, rb = rows(a), rows(b)
k = sorted(set(ra) & set(rb))
for m in ("jaccard_80", "hausdorff_mm", "jaccard_40"):
    x = np.array([ra[i][m] for i in k]); y = np.array([rb[i][m] for i in k])
    d = y - x
    p = wilcoxon(d).pvalue if np.any(d != 0) else 1.0
    print(f"{m}: {x.mean():.4f} -> {y.mean():.4f} ({d.mean():+.4f}; {int((d>0).sum())}/{int((d<0).sum())}; p {p:.3g}; n {len(k)})")
