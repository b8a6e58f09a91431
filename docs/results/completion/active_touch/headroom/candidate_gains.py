"""Which candidate move's contacts raise the true 40^3 Jaccard, and can anything the robot
knows predict it?  python candidate_gains.py OUT.json MESH_DIR INDICES N_CAND [MOVES_BEFORE]
(run as candidate_gains.py candidate_gains_a.json /tmp/tl_train 0,2,..,40 16 and 1,3,..,39 -> _b;
MESH_DIR: links to the 41 YCB training meshes outside the design set)

Per view (live protocol), after MOVES_BEFORE random moves of the view itself (0 default),
N_CAND candidate moves (the uncertainty policy's own candidates) are each
  * scored as the policy scores them (swept, contact, contact probability),
  * executed on the truth -> true gain of 40^3 Jaccard after re-completing,
  * executed on the completion's own mesh -> the network re-completed with those
    self-predicted contacts: entropy drop, mean |dp|, and the self-predicted J40 change
    of the completion against itself.
"""
import json, sys, time
import numpy as np
from visuotactile.completion.active_touch import _jaccard40, _complete, _execute
from visuotactile.sensing.active import candidate_moves, score_moves
from visuotactile.sensing.guarded_touch import execute_move
from visuotactile.hand.collision import ObjectCollider
from visuotactile.metrics import binary_entropy
from study_views import study_views

out, meshdir, idx, n_cand = sys.argv[1], sys.argv[2], [int(i) for i in sys.argv[3].split(",")], int(sys.argv[4])
before = int(sys.argv[5]) if len(sys.argv) > 5 else 0
rows = []
t0 = time.time()
for oi, spec, scene, view in study_views(meshdir, idx, moves=max(before, 1)):
    obs = view.observation
    tactile = obs.tactile[view.touch_moves < before] if before else np.zeros((0, 3))
    c0 = _complete(view, tactile, "cnn", {})
    j0 = _jaccard40(c0, view)
    p0 = c0.probabilities
    h0 = float(binary_entropy(p0).sum())
    rng = np.random.default_rng([oi, view.view, 5])
    moves = candidate_moves(c0, n_cand, seed=np.random.default_rng([oi, view.view, 7]), table=view.table)
    sw = score_moves(moves, c0, touched=tactile, table=view.table)
    ct = score_moves(moves, c0, touched=tactile, table=view.table, score_kind="contact")
    nf = score_moves(moves, c0, touched=tactile, table=view.table, fingers=False)
    self_col = ObjectCollider(c0.mesh)
    for i, m in enumerate(moves):
        pts, palm, cfg, sweep = _execute(view, scene, m, rng, 0.003)
        if len(pts):
            c1 = _complete(view, np.vstack([tactile, pts]), "cnn", {})
            gain = _jaccard40(c1, view) - j0
        else:
            gain = 0.0
        res = execute_move(self_col, m)
        sp = res.points
        if len(sp):
            cs = _complete(view, np.vstack([tactile, sp]), "cnn", {})
            ps = cs.probabilities
            dh = h0 - float(binary_entropy(ps).sum())
            dp = float(np.abs(ps - p0).sum())
            flips = int(((ps > 0.5) != (p0 > 0.5)).sum())
        else:
            dh = dp = 0.0; flips = 0
        d = m.direction
        tilt = float(np.degrees(np.arccos(np.clip(-d @ (m.position / np.linalg.norm(m.position)), -1, 1))))
        rows.append({"mesh": spec.name, "view": int(view.view), "cand": i, "j0": j0, "gain": gain,
                     "n_true": int(len(pts)), "n_self": int(len(sp)),
                     "swept": float(sw.score[i]), "contact": float(ct.score[i]), "nofinger": float(nf.score[i]),
                     "p_contact": float(sw.contact[i]), "dh": dh, "dp": dp, "flips": flips, "tilt": tilt,
                     "spread": float(m.spread)})
    print(spec.name, view.view, f"{time.time()-t0:.0f}s", flush=True)
    json.dump(rows, open(out, "w"))
