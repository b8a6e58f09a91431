"""Where the network is wrong against where it is unsure (live protocol, no touches), on
the views of candidate_gains.py: python entropy_and_errors.py MESH_DIR"""
import sys, numpy as np
from sklearn.metrics import roc_auc_score
from visuotactile.completion.active_touch import _complete
from study_views import study_views
from visuotactile.metrics import binary_entropy
conf, aucs, n_err, n_unsure_err = [], [], 0, 0
for oi, spec, scene, view in study_views(sys.argv[1]):
    c = _complete(view, np.zeros((0, 3)), "cnn", {})
    p = c.probabilities.ravel(); t = np.asarray(view.truth).ravel() > 0
    err = (p > 0.5) != t
    band = (p > 0.02) & (p < 0.98) | err          # voxels near the surface
    if err.sum() and (~err[band]).sum():
        aucs.append(roc_auc_score(err[band], binary_entropy(p[band])))
    n_err += err.sum(); n_unsure_err += (err & (p > 0.2) & (p < 0.8)).sum()
    conf.append(((err & ((p < 0.1) | (p > 0.9))).sum(), err.sum()))
c = np.array(conf)
print(f"{len(aucs)} views: AUROC of entropy for wrong voxels {np.mean(aucs):.3f} (median {np.median(aucs):.3f}); "
      f"wrong voxels with p in (0.2,0.8): {n_unsure_err / n_err:.1%}; confidently wrong (p<0.1 or >0.9): {c[:,0].sum()/c[:,1].sum():.1%}")
