"""Growth experiment: the new attention layers of a grown VTNet at a multiple of the learning
rate (a wrapper around visuotactile.train, to test the idea before building it in).

Run from the repository root: ``python grow_lr.py 10 train --data data/ft.h5 ... --hparam
layers=4 --init runs/cnn_ft3.pt --out runs/cnn_grow4x10.pt`` (the flags of live_grade.md).
"""
import sys
import torch
import visuotactile.train as T

SCALE = float(sys.argv[1])
captured = {}
_build = T.build_model
def build(*a, **k):
    net = _build(*a, **k)
    captured["net"] = net
    return net
T.build_model = build
_Adam = torch.optim.Adam
def Adam(params, lr, **kw):
    net = captured["net"]
    new, old = [], []
    for n, p in net.named_parameters():
        (new if n.startswith("context.layers.") and int(n.split(".")[2]) >= 2 else old).append(p)
    print(f"new params {sum(p.numel() for p in new)}, scale {SCALE}", flush=True)
    return _Adam([{"params": old, "lr_scale": 1.0}, {"params": new, "lr_scale": SCALE}], lr=lr, **kw)
T.torch.optim.Adam = Adam
orig_loop = T._loop
def loop(net, opt, *a, **k):
    # scale each group's rate at every update (the loop sets every group's lr itself)
    base_step = opt.step
    def step(*sa, **sk):
        saved = [g["lr"] for g in opt.param_groups]
        for g in opt.param_groups:
            g["lr"] = g["lr"] * g.get("lr_scale", 1.0)
        out = base_step(*sa, **sk)
        for g, l in zip(opt.param_groups, saved):
            g["lr"] = l
        return out
    opt.step = step
    return orig_loop(net, opt, *a, **k)
T._loop = loop
from visuotactile.cli import main
sys.exit(main(sys.argv[2:]))
