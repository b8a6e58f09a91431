"""The swept score with the disagreement of several networks (BALD: Houlsby et al. 2011,
"Bayesian active learning for classification and preference learning") as its
uncertainty, against the true gains of candidate_gains.py (the same views and candidates):

    python snapshot_disagreement.py MESH_DIR MODELS candidate_gains_a.json.gz candidate_gains_b.json

MODELS: comma-separated networks beside the shipped `cnn` (checkpoint paths or shipped
names).  Run from the repository root.  Its two runs (output in snapshot_disagreement.txt):
runs/cnn_ft.pt,runs/cnn_ft2.pt,runs/cnn_ft4.pt,depth-cnn (the first, second and fourth
fine-tunes of `cnn`, whose commands its model card gives, and `depth-cnn`), and the first
`cnn` the project shipped (`git show c99afcb:src/visuotactile/models/weights/cnn.pt`),
trained independently on other data.
"""
import sys
from collections import defaultdict

import numpy as np
from scipy.stats import spearmanr, wilcoxon

from study_views import study_views
from visuotactile.completion.active_touch import _complete
from visuotactile.io import read_json
from visuotactile.metrics import binary_entropy
from visuotactile.sensing.active import candidate_moves, score_moves


def bald(P):
    """Mutual information of the members' predictions, per voxel (P: members first)."""
    return np.maximum(binary_entropy(P.mean(0)) - binary_entropy(P).mean(0), 0).astype(np.float32)


def main(meshdir, models, files):
    gains = defaultdict(dict)
    for f in files:
        for r in read_json(f):
            gains[(r["mesh"], r["view"])][r["cand"]] = r["gain"]
    out = []
    for oi, spec, scene, view in study_views(meshdir):
        key = (spec.name, int(view.view))
        if key not in gains:
            continue
        c0 = _complete(view, np.zeros((0, 3)), "cnn", {})
        P = np.stack([c0.probabilities] + [_complete(view, np.zeros((0, 3)), "cnn", {"model": m}).probabilities
                                           for m in models])
        moves = candidate_moves(c0, 16, seed=np.random.default_rng([oi, view.view, 7]), table=view.table)
        s_bald = score_moves(moves, c0, uncertainty=bald(P), table=view.table).score
        s_mean = score_moves(moves, None, grid=c0.grid, probabilities=P.mean(0), table=view.table).score
        out.append((np.array([gains[key][i] for i in range(16)]), s_bald, s_mean))
    for j, name in ((1, "BALD of cnn and " + ", ".join(models)), (2, "entropy of their mean")):
        rho = np.nanmean([spearmanr(o[j], o[0])[0] for o in out if np.ptp(o[j]) > 0])
        d = np.array([o[0][np.argmax(o[j])] - o[0].mean() for o in out])
        print(f"{name}: rho {rho:+.3f}, pick - random {d.mean():+.4f} (p {wilcoxon(d)[1]:.3f}), {len(out)} views")


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2].split(","), sys.argv[3:])
