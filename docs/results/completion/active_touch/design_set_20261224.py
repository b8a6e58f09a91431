"""Design-set diagnostics of touch policies: python design.py OUT.json variant,variant ..."""
import json, sys, time
import numpy as np
from visuotactile.dataset.build import load_spec, mesh_specs
from visuotactile.completion.active_touch import _jaccard40, explore_view
from visuotactile.experiments.evaluate import score_completion
from visuotactile.simulation import ObjectScene, protocol_sensing, simulate_views

VARIANTS = {"random": ("random", {}), "candidates": ("candidates", {}),
            "swept": ("uncertainty", {}),
            "contact4": ("uncertainty", {"score_kind": "contact", "lookahead": 4}),
            }
extra = json.loads(sys.argv[3]) if len(sys.argv) > 3 else {}
for k, v in extra.items():
    VARIANTS[k] = tuple(v)
names = sys.argv[2].split(",")
meshdir = sys.argv[4] if len(sys.argv) > 4 else "/tmp/tl_design"
K = 6
rows, sensing = [], protocol_sensing("live", moves=K)
t0 = time.time()
for oi, spec in enumerate(mesh_specs(meshdir)):
    mesh = load_spec(spec)[0]
    scene = ObjectScene(spec.name, mesh)
    for view in simulate_views(spec.name, mesh, 3, seed=[0, oi], sensing=sensing, scene=scene):
        first = None
        for name in names:
            policy, options, *kw = VARIANTS[name]
            steps = explore_view(view, scene, policy, K, seed=0, score_options=options, first=first, **(kw[0] if kw else {}))
            first = steps[0].completion
            cam = np.zeros(3)
            for s in steps:
                r = {"mesh": spec.name, "view": view.view, "variant": name, "moves": s.moves,
                     "j40": _jaccard40(s.completion, view), "contacts": int(len(s.tactile)),
                     "new": int(len(s.contacts)) if s.contacts is not None else 0}
                if s.moves in (0, 1, 2, 3, 4, 6):
                    r["j80"] = score_completion(s.completion, view)["jaccard_80"]
                if s.move is not None:
                    d = s.move.direction; c = s.completion
                    r["score"] = s.score
                    r["tilt_deg"] = float(np.degrees(np.arccos(np.clip(-d @ (s.move.position / np.linalg.norm(s.move.position)), -1, 1))))
                rows.append(r)
        print(spec.name, view.view, f"{time.time()-t0:.0f}s", flush=True)
json.dump(rows, open(sys.argv[1], "w"))
