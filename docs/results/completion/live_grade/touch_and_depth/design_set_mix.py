"""Design-set check: cnn, depth-cnn and their probability average (live protocol, 6 moves)."""
import json, sys, time
import numpy as np
from visuotactile.dataset.build import load_spec, mesh_specs
from visuotactile.completion import complete
from visuotactile.completion.cnn import resolve_model
from visuotactile.experiments.evaluate import score_completion
from visuotactile.simulation import ObjectScene, protocol_sensing, simulate_views, grid_touches

cnn, dcnn = resolve_model(None, "cnn"), resolve_model(None, "depth-cnn")

class Mix:
    input_mode, channels = "depth+tactile", "separate+offsets"
    def __init__(self, w): self.w = w
    def predict_proba(self, x):
        return self.w * cnn.predict_proba(x) + (1 - self.w) * dcnn.predict_proba(x[:, [0, 2, 3, 4]])

meshdir, protocol, out = sys.argv[1], sys.argv[2], sys.argv[3]
ws = [0.5, 0.7]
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
        r["depth-cnn"] = score_completion(complete(obs.depth, None, method="depth-cnn"), view)["jaccard_80"]
        for w in ws:
            r[f"mix{w}"] = score_completion(complete(obs.depth, t, method="cnn", model=Mix(w)), view)["jaccard_80"]
        rows.append(r); print(r, f"{time.time()-t0:.0f}s", flush=True)
json.dump(rows, open(out, "w"))
keys = ["cnn", "depth-cnn"] + [f"mix{w}" for w in ws]
for k in keys: print(k, round(float(np.mean([r[k] for r in rows])), 4))
