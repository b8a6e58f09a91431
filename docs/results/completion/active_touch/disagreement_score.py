"""Design set: the uncertainty policy scored by the disagreement of the touch and depth networks
(mutual information of their two predictions, BALD; Houlsby et al. 2011) instead of the touch
network's own entropy. python disagreement_score.py OUT.json VARIANTS MESH_DIR INDICES  (variants: random, swept, bald; INDICES: the meshes' places in MESH_DIR, e.g. 0,1,2)"""
import json, sys, time
import numpy as np
from visuotactile.dataset.build import load_spec, mesh_specs
from visuotactile.completion import cnn as cnnmod
from visuotactile.completion.active_touch import _jaccard40, explore_view
from visuotactile.experiments.evaluate import score_completion
from visuotactile.metrics import binary_entropy
from visuotactile.simulation import ObjectScene, protocol_sensing, simulate_views

touch_net, depth_net = cnnmod.resolve_model(None, "cnn"), cnnmod.resolve_model(None, "depth-cnn")


class Disagree:
    """cnn's probabilities; remembers the mutual information of cnn and depth-cnn."""
    input_mode, channels = touch_net.input_mode, touch_net.channels
    last = None

    def predict_proba(self, x, batch_size=32, precision="fp32"):
        a = touch_net.predict_proba(x)
        b = depth_net.predict_proba(x[:, [0, 2, 3, 4]])
        Disagree.last = (a, binary_entropy(0.5 * (a + b)) - 0.5 * (binary_entropy(a) + binary_entropy(b)))
        return a


_entropy = cnnmod.binary_entropy


def patched(prob):
    if Disagree.last is not None and Disagree.last[0].shape[1:] == prob.shape and np.array_equal(Disagree.last[0][0], prob):
        return np.maximum(Disagree.last[1][0], 0).astype(np.float32)
    return _entropy(prob)


VARIANTS = {"random": ("random", {}), "swept": ("uncertainty", {}), "bald": ("uncertainty", {"model": Disagree()}),
            "candidates": ("candidates", {})}
names = sys.argv[2].split(",")
if "bald" in names:
    cnnmod.binary_entropy = patched
K = 6
rows, sensing = [], protocol_sensing("live", moves=K)
t0 = time.time()
for oi, spec in enumerate(mesh_specs(sys.argv[3])):
    if oi not in [int(i) for i in sys.argv[4].split(",")]: continue
    mesh = load_spec(spec)[0]
    scene = ObjectScene(spec.name, mesh)
    for view in simulate_views(spec.name, mesh, 3, seed=[0, oi], sensing=sensing, scene=scene):
        for name in names:
            policy, options = VARIANTS[name]
            steps = explore_view(view, scene, policy, K, seed=0, method_options=options)
            for s in steps:
                if s.moves in (0, 1, 2, 3, 4, 6):
                    rows.append({"mesh": spec.name, "view": view.view, "variant": name, "moves": s.moves,
                                 "j80": score_completion(s.completion, view)["jaccard_80"]})
        print(spec.name, view.view, f"{time.time()-t0:.0f}s", flush=True)
json.dump(rows, open(sys.argv[1], "w"))
