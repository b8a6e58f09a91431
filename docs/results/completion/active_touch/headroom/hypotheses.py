"""Expected gain under the network's own hypotheses: the object as the completion at
probability 0.3 (grown), 0.5 and 0.7 (shrunk); each candidate executed on each, re-completed,
its J40 gain scored against that hypothesis.  Against the true gain, within view.
python hypotheses.py OUT.json MESH_DIR INDICES N_CAND (as candidate_gains.py)"""
import json, sys, time
import numpy as np
from visuotactile.completion.active_touch import _jaccard40, _complete, _execute
from visuotactile.completion.surface import marching_cubes
from visuotactile.sensing.active import candidate_moves, score_moves
from visuotactile.sensing.guarded_touch import execute_move
from visuotactile.hand.collision import ObjectCollider
from visuotactile.metrics import jaccard
from study_views import study_views
from visuotactile.voxelize import solid_occupancy

out, meshdir, idx, n_cand = sys.argv[1], sys.argv[2], [int(i) for i in sys.argv[3].split(",")], int(sys.argv[4])
LEVELS = (0.3, 0.5, 0.7)
rows, t0 = [], time.time()
def occ(c, grid):
    return c.occupancy if c.occupancy is not None else solid_occupancy(c.mesh, grid)
for oi, spec, scene, view in study_views(meshdir, idx):
    c0 = _complete(view, np.zeros((0, 3)), "cnn", {})
    g = view.grid; p0 = c0.probabilities; o0 = occ(c0, g)
    j0 = _jaccard40(c0, view)
    hyps = []
    for lv in LEVELS:
        if (p0 > lv).sum() < 10: continue
        m_h = marching_cubes(p0, g.origin + g.voxel_size / 2.0, g.voxel_size, lv)
        hyps.append((lv, ObjectCollider(m_h), p0 > lv))
    rng = np.random.default_rng([oi, view.view, 5])
    moves = candidate_moves(c0, n_cand, seed=np.random.default_rng([oi, view.view, 7]), table=view.table)
    sw = score_moves(moves, c0, table=view.table)
    for i, m in enumerate(moves):
        pts = _execute(view, scene, m, rng, 0.003)[0]
        gain = _jaccard40(_complete(view, pts, "cnn", {}), view) - j0 if len(pts) else 0.0
        r = {"mesh": spec.name, "view": int(view.view), "cand": i, "gain": gain, "swept": float(sw.score[i])}
        for lv, col, t_h in hyps:
            sp = execute_move(col, m).points
            if len(sp):
                sp = sp + rng.normal(0, 0.003, sp.shape)
                r[f"h{lv}"] = float(jaccard(occ(_complete(view, sp, "cnn", {}), g), t_h) - jaccard(o0, t_h))
            else:
                r[f"h{lv}"] = 0.0
        rows.append(r)
    print(spec.name, view.view, f"{time.time()-t0:.0f}s", flush=True)
    json.dump(rows, open(out, "w"))
