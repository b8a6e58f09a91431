"""The swept score with the disagreement of the cnn's fine-tune snapshots (BALD: Houlsby
et al. 2011) as the uncertainty, against the true gains of candidate_gains.py (the same
views and candidates).  Run from the repository root, where runs/ holds the checkpoints of
the first, second and fourth fine-tunes (the model card of cnn has their commands):
python snapshot_disagreement.py MESH_DIR candidate_gains_a.json candidate_gains_b.json
(its output: snapshot_disagreement.txt)"""
import json, sys
from collections import defaultdict
import numpy as np
from scipy.stats import spearmanr, wilcoxon
from visuotactile.completion.active_touch import _complete
from visuotactile.sensing.active import candidate_moves, score_moves
from visuotactile.metrics import binary_entropy
from study_views import study_views
gains = defaultdict(dict)
for f in sys.argv[2:]:
    for r in json.load(open(f)): gains[(r["mesh"], r["view"])][r["cand"]] = r["gain"]
SNAPS = [f"runs/cnn_ft{s}.pt" for s in ("", "2", "4")] + ["depth-cnn"]
out = []
for oi, spec, scene, view in study_views(sys.argv[1]):
    key = (spec.name, int(view.view))
    if key not in gains: continue
    c0 = _complete(view, np.zeros((0, 3)), "cnn", {})
    ps = [c0.probabilities] + [_complete(view, np.zeros((0, 3)), "cnn", {"model": m}).probabilities for m in SNAPS]
    P = np.stack(ps)
    bald = np.maximum(binary_entropy(P.mean(0)) - binary_entropy(P).mean(0), 0).astype(np.float32)
    bald_ft = P[:4]; bald_ft = np.maximum(binary_entropy(bald_ft.mean(0)) - binary_entropy(bald_ft).mean(0), 0).astype(np.float32)
    moves = candidate_moves(c0, 16, seed=np.random.default_rng([oi, view.view, 7]), table=view.table)
    s_all = score_moves(moves, c0, uncertainty=bald, table=view.table).score
    s_ft = score_moves(moves, c0, uncertainty=bald_ft, table=view.table).score
    s_mean = score_moves(moves, None, grid=c0.grid, probabilities=P.mean(0), table=view.table).score
    g = np.array([gains[key][i] for i in range(16)])
    out.append((g, s_all, s_ft, s_mean))
    print(key, flush=True)
for j, name in enumerate(["BALD, 4 snapshots + depth-cnn", "BALD, 4 snapshots", "entropy of their mean"], 1):
    rho = np.nanmean([spearmanr(o[j], o[0])[0] for o in out if np.ptp(o[j]) > 0])
    d = np.array([o[0][np.argmax(o[j])] - o[0].mean() for o in out])
    print(f"{name}: rho {rho:+.3f}, pick - random {d.mean():+.4f} (p {wilcoxon(d)[1]:.3f}), {len(out)} views")
