"""Perfect-grid ceiling with one Kinect noise component at a time removed."""
import sys, json, functools
from pathlib import Path
import numpy as np
import visuotactile.simulation as sim
import visuotactile.sensing.noise as N
from visuotactile.objects.folder import load_mesh_folder
from visuotactile.completion.surface import carved_surface
from visuotactile.metrics import mesh_jaccard

HERE = Path(__file__).resolve().parent

folder, part = sys.argv[1], sys.argv[2]
kw = {"full": {}, "no_silhouette_loss": dict(edge_dropout=0.0, grazing_deg=89.9),
      "no_lateral": dict(lateral_px=0.0), "no_quantisation": dict(disparity_step=1e-6),
      "no_axial": {}, "only_silhouette_loss": dict(lateral_px=0.0, disparity_step=1e-6)}[part]
if part in ("no_axial", "only_silhouette_loss"):
    N.axial_sigma = lambda z: 0.0 * np.asarray(z, dtype=np.float64)
sim.KinectNoise = functools.partial(N.KinectNoise, **kw)
sensing = sim.protocol_sensing(None, "kinect", "algorithm1")
rows = []
for oi, (name, mesh) in enumerate(load_mesh_folder(folder, skip_invalid=True)):
    for view in sim.simulate_views(name, mesh, 3, seed=[0, oi], sensing=sensing):
        prob = view.truth.astype(np.float32)
        t = sim.grid_touches(view)
        d = view.observation.depth
        r = dict(mesh=name, view=view.view,
                 default=float(mesh_jaccard(carved_surface(prob, view.grid, d, t), view.truth_mesh)),
                 nodepth=float(mesh_jaccard(carved_surface(prob, view.grid, None, t), view.truth_mesh)))
        rows.append(r)
print(part, "MEAN", {k: round(float(np.mean([r[k] for r in rows])), 4) for k in ("default", "nodepth")}, len(rows))
json.dump(rows, open(HERE / f"parts_{part}.json", "w"))
