"""How much a touch policy could gain at all: an oracle that knows the object but not the
hand's contact-localisation error.

The `oracle` policy (visuotactile.completion.active_touch.explore_view) keeps, of its
candidates, the one whose *executed* contacts raised the true 40^3 Jaccard most: it also
selects the luckiest draw of the contact error, which no policy can.  The honest oracle
here judges each of its candidates by the contacts it would make without error, then
executes the chosen move with a fresh error draw, as a robot would.  Run on one set of
views beside `random`, `uncertainty` and the shipped `oracle`:

    python honest_oracle.py OUT.json MESH_DIR INDICES [N_CAND] [VIEWS]

INDICES: the meshes' places in MESH_DIR (e.g. 0,2,4); the views are evaluate's (seed
[0, i], the live protocol with 6 moves), so `random` is `evaluate --protocol live
--touch-policy random`'s.
"""
import json
import sys
import time

import numpy as np

from visuotactile.completion.active_touch import (_complete, _execute, _jaccard40, _obstacles,
                                                  explore_view)
from visuotactile.experiments.evaluate import score_completion
from visuotactile.sensing.active import candidate_moves
from study_views import study_views

K, SCORED, ERROR = 6, (0, 1, 2, 3, 4, 6), 0.003


def honest_oracle(view, scene, n_moves, n_cand, first):
    """Greedy on the true 40^3 Jaccard of exact contacts; executed with fresh error."""
    completion, tactile = first, np.zeros((0, 3))
    stops = _obstacles(view, scene)
    out = [completion]
    for k in range(n_moves):
        moves = candidate_moves(completion, 64, seed=np.random.default_rng([0, int(view.view), 0xAC7, k]),
                                table=view.table)
        pick = np.random.default_rng([int(view.view), k, 17]).choice(len(moves), n_cand, replace=False)
        best, best_j = None, -np.inf
        for i in pick:
            pts = _execute(view, scene, moves[i], None, 0.0, obstacles=stops)[0]
            j = _jaccard40(_complete(view, np.vstack([tactile, pts]), "cnn", {}), view) if len(pts) else -1.0
            if j > best_j:
                best, best_j = moves[i], j
        pts = _execute(view, scene, best, np.random.default_rng([int(view.view), k, 99]), ERROR,
                       obstacles=stops)[0]
        if len(pts):
            tactile = np.vstack([tactile, pts])
            completion = _complete(view, tactile, "cnn", {})
        out.append(completion)
    return out


if __name__ == "__main__":
    out_path, meshdir = sys.argv[1], sys.argv[2]
    idx = [int(i) for i in sys.argv[3].split(",")]
    n_cand = int(sys.argv[4]) if len(sys.argv) > 4 else 16
    n_views = int(sys.argv[5]) if len(sys.argv) > 5 else 3
    rows, t0 = [], time.time()
    for oi, spec, scene, view in study_views(meshdir, idx, n_views, seed=0, moves=K):
        first = None
        runs = {}
        for policy in ("random", "uncertainty", "oracle"):
            steps = explore_view(view, scene, policy, K, seed=0, first=first)
            first = steps[0].completion
            runs[policy] = [s.completion for s in steps]
        runs["honest"] = honest_oracle(view, scene, K, n_cand, first)
        for policy, comps in runs.items():
            for k in SCORED:
                rows.append({"mesh": spec.name, "view": int(view.view), "policy": policy, "moves": k,
                             "j40": _jaccard40(comps[k], view),
                             "j80": score_completion(comps[k], view)["jaccard_80"]})
        print(spec.name, view.view, f"{time.time() - t0:.0f}s", flush=True)
        with open(out_path, "w") as f:
            json.dump(rows, f)
