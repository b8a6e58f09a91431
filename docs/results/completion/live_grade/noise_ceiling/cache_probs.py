"""Cache cnn probabilities for views of a folder under a protocol (for extractor variants)."""
import sys, pickle
import numpy as np
from visuotactile.objects.folder import load_mesh_folder
from visuotactile.simulation import protocol_sensing, simulate_views, grid_touches, PROTOCOLS
from visuotactile.completion import complete

folder, protocol, out, seed0 = sys.argv[1], sys.argv[2], sys.argv[3], int(sys.argv[4])
method = sys.argv[5] if len(sys.argv) > 5 else "cnn"
noise, touch = PROTOCOLS[protocol]
sensing = protocol_sensing(None, noise, touch, moves=6, contact_error=0.003)
items = []
for oi, (name, mesh) in enumerate(load_mesh_folder(folder, skip_invalid=True)):
    for view in simulate_views(name, mesh, 3, seed=[seed0, oi], sensing=sensing):
        obs = view.observation
        t = None if method == "depth-cnn" else grid_touches(view)
        c = complete(obs.depth, t, method=method)
        items.append(dict(name=name, view=view.view, depth=obs.depth, touches=t,
                          prob=c.probabilities, grid=view.grid, truth=view.truth,
                          truth_mesh=view.truth_mesh, sweeps=obs.free_space() if touch == "hand" else None))
        print(name, view.view, flush=True)
pickle.dump(items, open(out, "wb"))
