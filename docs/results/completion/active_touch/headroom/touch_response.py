"""How the network answers a touch: the voxels a move's contacts change, near them (within 4
voxels) and far, for harmful and helpful moves (live views of candidate_gains.py, 16
candidates each): python touch_response.py MESH_DIR INDICES (output: touch_response.txt)"""
import sys

import numpy as np
from scipy import ndimage

from study_views import study_views
from visuotactile.completion.active_touch import _complete, _execute
from visuotactile.sensing.active import candidate_moves
from visuotactile.voxelize import solid_occupancy
meshdir, idx = sys.argv[1], [int(i) for i in sys.argv[2].split(",")]
res, views = [], 0
for oi, spec, scene, view in study_views(meshdir, idx):
    c0 = _complete(view, np.zeros((0, 3)), "cnn", {})
    o0 = c0.occupancy if c0.occupancy is not None else solid_occupancy(c0.mesh, view.grid)
    t = np.asarray(view.truth) > 0
    rng = np.random.default_rng([oi, view.view, 5])
    moves = candidate_moves(c0, 16, seed=np.random.default_rng([oi, view.view, 7]), table=view.table)
    for m in moves:
        pts = _execute(view, scene, m, rng, 0.003)[0]
        if not len(pts): continue
        c1 = _complete(view, pts, "cnn", {})
        o1 = c1.occupancy if c1.occupancy is not None else solid_occupancy(c1.mesh, view.grid)
        g = view.grid
        ijk = np.clip(np.floor((pts - g.origin) / g.voxel_size).astype(int), 0, g.dim - 1)
        mark = np.zeros(t.shape, bool); mark[tuple(ijk.T)] = True
        dist = ndimage.distance_transform_edt(~mark)
        fp0, fn0 = (o0 & ~t), (~o0 & t)
        fp1, fn1 = (o1 & ~t), (~o1 & t)
        near = dist <= 4
        j0 = (o0 & t).sum() / (o0 | t).sum(); j1 = (o1 & t).sum() / (o1 | t).sum()
        # contacts inside the truth's surface band?  distance of contacts to the true surface in voxels
        surf = t ^ ndimage.binary_erosion(t)
        dsurf = ndimage.distance_transform_edt(~surf)[tuple(ijk.T)]
        res.append((j1 - j0, int(fp1.sum() - fp0.sum()), int(fn1.sum() - fn0.sum()),
                    int((fp1 & near).sum() - (fp0 & near).sum()), int((fn1 & near).sum() - (fn0 & near).sum()),
                    int((fp1 & ~near).sum() - (fp0 & ~near).sum()), int((fn1 & ~near).sum() - (fn0 & ~near).sum()),
                    float(np.median(dsurf)), int(len(pts)), int(((o0 != o1)).sum()), int(((o0 != o1) & near).sum())))
    views += 1
r = np.array(res)
neg, pos = r[:, 0] < 0, r[:, 0] > 0
print(f"{views} views, {len(r)} moves that touched")
names = ["dJ", "dFP", "dFN", "dFP near", "dFN near", "dFP far", "dFN far", "contact-surface vox", "n", "changed", "changed near"]
for lab, m in (("harmful", neg), ("helpful", pos)):
    print(lab, m.sum(), " ".join(f"{n}={r[m, i].mean():.3f}" for i, n in enumerate(names)))
