"""Design-set check: cnn against the mean of cnn and its previous snapshot (runs/cnn_ft.pt)."""
import json, sys, time
import numpy as np
from visuotactile.dataset.build import load_spec, mesh_specs
from visuotactile.completion import complete
from visuotactile.completion.cnn import resolve_model
from visuotactile.experiments.evaluate import score_completion
from visuotactile.models import Ensemble
from visuotactile.simulation import ObjectScene, protocol_sensing, simulate_views, grid_touches

snap = Ensemble([resolve_model(None, "cnn"), resolve_model("runs/cnn_ft.pt", "cnn")])
meshdir, protocol, out = sys.argv[1], sys.argv[2], sys.argv[3]
rows, sensing = [], protocol_sensing(protocol, moves=6) if protocol in ("live", "hand") else protocol_sensing(protocol)
t0 = time.time()
for oi, spec in enumerate(mesh_specs(meshdir)):
    mesh = load_spec(spec)[0]
    scene = ObjectScene(spec.name, mesh)
    for view in simulate_views(spec.name, mesh, 3, seed=[0, oi], sensing=sensing, scene=scene):
        obs = view.observation
        t = grid_touches(view)
        r = {"mesh": spec.name, "view": view.view}
        r["cnn"] = score_completion(complete(obs.depth, t, method="cnn"), view)["jaccard_80"]
        r["snap"] = score_completion(complete(obs.depth, t, method="cnn", model=snap), view)["jaccard_80"]
        rows.append(r); print(r, f"{time.time()-t0:.0f}s", flush=True)
json.dump(rows, open(out, "w"))
