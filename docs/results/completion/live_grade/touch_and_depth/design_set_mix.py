"""Design-set check of averaged networks (live_grade.md, "depth-cnn at equal training, and the
touch and depth networks averaged").

    python design_set_mix.py MESH_DIR PROTOCOL OUT.json            # cnn, depth-cnn, their means
    python design_set_mix.py MESH_DIR PROTOCOL OUT.json snapshots  # cnn and cnn + runs/cnn_ft.pt

Each view of the folder's meshes (3 per mesh, evaluate's seed [0, i]; 6 guarded moves for the
hand protocols) is completed by each variant and scored by mesh Jaccard at 80^3.
"""
import json, sys, time
import numpy as np
from visuotactile.dataset.build import load_spec, mesh_specs
from visuotactile.completion import complete
from visuotactile.completion.cnn import resolve_model
from visuotactile.experiments.evaluate import score_completion
from visuotactile.models import Ensemble
from visuotactile.simulation import ObjectScene, protocol_sensing, simulate_views, grid_touches

meshdir, protocol, out = sys.argv[1], sys.argv[2], sys.argv[3]
cnn = resolve_model(None, "cnn")
if len(sys.argv) > 4 and sys.argv[4] == "snapshots":
    # the shipped cnn and the first fine-tune it grew from, averaged
    variants = {"snap": Ensemble([cnn, resolve_model("runs/cnn_ft.pt", "cnn")])}
    depth_only = False
else:
    variants = {f"mix{w}": [("cnn", w), ("depth-cnn", 1.0 - w)] for w in (0.5, 0.7)}
    depth_only = True
sensing = protocol_sensing(protocol, moves=6) if protocol in ("live", "hand") else protocol_sensing(protocol)
rows, t0 = [], time.time()
for oi, spec in enumerate(mesh_specs(meshdir)):
    mesh = load_spec(spec)[0]
    scene = ObjectScene(spec.name, mesh)
    for view in simulate_views(spec.name, mesh, 3, seed=[0, oi], sensing=sensing, scene=scene):
        obs, touches = view.observation, grid_touches(view)
        r = {"mesh": spec.name, "view": view.view,
             "cnn": score_completion(complete(obs.depth, touches, method="cnn"), view)["jaccard_80"]}
        if depth_only:
            r["depth-cnn"] = score_completion(complete(obs.depth, None, method="depth-cnn"),
                                              view)["jaccard_80"]
        for name, model in variants.items():
            r[name] = score_completion(complete(obs.depth, touches, method="cnn", model=model),
                                       view)["jaccard_80"]
        rows.append(r)
        print(r, f"{time.time() - t0:.0f}s", flush=True)
json.dump(rows, open(out, "w"))
for k in rows[0]:
    if k not in ("mesh", "view"):
        print(k, round(float(np.mean([r[k] for r in rows])), 4))
