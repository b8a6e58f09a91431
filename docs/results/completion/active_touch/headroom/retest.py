"""Test-retest of a move's true gain: each candidate executed on the truth with two
independent contact-localisation error draws (3 mm) and with none.
python retest.py OUT.json MESH_DIR INDICES N_CAND (as candidate_gains.py)"""
import json, sys, time
import numpy as np
from visuotactile.completion.active_touch import _jaccard40, _complete, _execute
from visuotactile.sensing.active import candidate_moves, score_moves
from study_views import study_views

out, meshdir, idx, n_cand = sys.argv[1], sys.argv[2], [int(i) for i in sys.argv[3].split(",")], int(sys.argv[4])
rows, t0 = [], time.time()
for oi, spec, scene, view in study_views(meshdir, idx):
    c0 = _complete(view, np.zeros((0, 3)), "cnn", {})
    j0 = _jaccard40(c0, view)
    moves = candidate_moves(c0, n_cand, seed=np.random.default_rng([oi, view.view, 7]), table=view.table)
    sw = score_moves(moves, c0, table=view.table)
    for i, m in enumerate(moves):
        r = {"mesh": spec.name, "view": int(view.view), "cand": i, "j0": j0, "swept": float(sw.score[i])}
        for key, err, s in (("gain", 0.003, 5), ("gain_b", 0.003, 6), ("gain_0", 0.0, 7)):
            pts = _execute(view, scene, m, np.random.default_rng([oi, view.view, s, i]), err)[0]
            r[key] = (_jaccard40(_complete(view, pts, "cnn", {}), view) - j0) if len(pts) else 0.0
            r["n_true"] = int(len(pts))
        rows.append(r)
    print(spec.name, view.view, f"{time.time()-t0:.0f}s", flush=True)
    json.dump(rows, open(out, "w"))
