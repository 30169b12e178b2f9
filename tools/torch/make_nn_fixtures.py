#!/usr/bin/env python3
"""Writes the PyTorch reference values of r4d's nn tests to tests/fixtures/nn/*.json.

Run with Debian's python3-torch:  /usr/bin/python3 tools/torch/make_nn_fixtures.py [--check]
--check regenerates the values in memory and compares them with the committed files (exit 1 on
a difference beyond 1e-6), so a CTest can show that the fixtures still come from this script.
"""
import json
import math
import pathlib
import sys
import warnings

import torch

ROOT = pathlib.Path(__file__).resolve().parents[2]
OUT = ROOT / "tests" / "fixtures" / "nn"


def t(x):
    return x.detach().to(torch.float64).tolist()


def layers():
    g = torch.Generator().manual_seed(1)
    r = lambda *s: torch.rand(*s, generator=g) * 2 - 1  # noqa: E731
    out = {}

    lin = torch.nn.Linear(13, 7)
    with torch.no_grad():
        lin.weight.copy_(r(7, 13))
        lin.bias.copy_(r(7))
    x, dy = r(4, 13).requires_grad_(), r(4, 7)
    y = lin(x)
    y.backward(dy)
    out["linear"] = dict(x=t(x), weight=t(lin.weight), bias=t(lin.bias), y=t(y), dy=t(dy), dx=t(x.grad),
                         dweight=t(lin.weight.grad), dbias=t(lin.bias.grad))

    ln = torch.nn.LayerNorm(6, eps=1e-5)
    with torch.no_grad():
        ln.weight.copy_(r(6) + 1)
        ln.bias.copy_(r(6))
    x, dy = (r(3, 6) * 3 + 2).requires_grad_(), r(3, 6)
    y = ln(x)
    y.backward(dy)
    out["layer_norm"] = dict(eps=1e-5, x=t(x), weight=t(ln.weight), bias=t(ln.bias), y=t(y), dy=t(dy), dx=t(x.grad),
                             dweight=t(ln.weight.grad), dbias=t(ln.bias.grad))

    x = r(4, 5) * 6
    out["selu"] = dict(x=t(x), y=t(torch.nn.functional.selu(x)))
    out["softplus"] = [dict(beta=b, threshold=th, x=t(x), y=t(torch.nn.functional.softplus(x, b, th)))
                       for b, th in [(1.0, 20.0), (2.0, 4.0), (0.5, 1.0)]]

    sizes = [3, 1, 4]
    scores = r(8, 2) * 4
    y = torch.cat([torch.softmax(s, dim=0) for s in torch.split(scores, sizes)])
    out["set_softmax"] = dict(sizes=sizes, scores=t(scores), y=t(y))

    # The MLP with r4d's names: layers.<i>.linear / layers.<i>.norm, the last block a bare Linear.
    widths = [5, 8, 6, 3]
    blocks = torch.nn.ModuleList()
    for i in range(len(widths) - 1):
        block = torch.nn.Module()
        block.linear = torch.nn.Linear(widths[i], widths[i + 1])
        if i + 2 < len(widths):
            block.norm = torch.nn.LayerNorm(widths[i + 1])
        blocks.append(block)
    mlp = torch.nn.Module()
    mlp.layers = blocks
    with torch.no_grad():
        for p in mlp.parameters():
            p.copy_(r(*p.shape))
    x = r(4, 5)
    h = x
    for i, b in enumerate(mlp.layers):
        h = b.linear(h)
        if hasattr(b, "norm"):
            h = torch.relu(b.norm(h))
    out["mlp"] = dict(widths=widths, state={k: t(v) for k, v in mlp.state_dict().items()}, x=t(x), y=t(h))
    return out


def losses():
    g = torch.Generator().manual_seed(2)
    pred = torch.rand(4, 3, generator=g) * 4 - 2
    target = torch.rand(4, 3, generator=g) * 4 - 2
    mask = torch.ones(4, 3)
    mask[1, 2] = 0
    mask[3, :] = 0
    F = torch.nn.functional
    fns = {"smooth_l1": lambda p, y: F.smooth_l1_loss(p, y, reduction="none", beta=0.5),
           "l1": lambda p, y: F.l1_loss(p, y, reduction="none"),
           "mse": lambda p, y: F.mse_loss(p, y, reduction="none")}
    out = dict(pred=t(pred), target=t(target), mask=t(mask), beta=0.5, cases=[])
    for name, fn in fns.items():
        for reduction in ["mean", "sum", "none"]:
            for masked in [False, True]:
                p = pred.clone().requires_grad_()
                m = mask if masked else torch.ones_like(mask)
                el = fn(p, target) * m
                value = el.sum() / m.sum() if reduction == "mean" else el.sum()
                value.backward()
                out["cases"].append(dict(loss=name, reduction=reduction, masked=masked, value=value.item(),
                                         elements=t(el), grad=t(p.grad)))
    return out


def optim():
    g = torch.Generator().manual_seed(3)
    x = torch.rand(8, 4, generator=g) * 2 - 1
    y = torch.rand(8, 3, generator=g) * 2 - 1
    w0 = torch.rand(3, 4, generator=g) - 0.5
    b0 = torch.rand(3, generator=g) - 0.5
    configs = [
        ("sgd", dict(lr=0.1, momentum=0.9, weight_decay=0.01)),
        ("sgd", dict(lr=0.1, momentum=0.9, nesterov=True)),
        ("sgd", dict(lr=0.1)),
        ("adam", dict(lr=0.01, weight_decay=0.01)),
        ("adam", dict(lr=0.05, betas=(0.8, 0.99), eps=1e-6)),
        ("adamw", dict(lr=0.01, weight_decay=0.1)),
    ]
    out = dict(x=t(x), y=t(y), weight=t(w0), bias=t(b0), steps=5, loss="mse_mean", runs=[])
    for name, cfg in configs:
        lin = torch.nn.Linear(4, 3)
        with torch.no_grad():
            lin.weight.copy_(w0)
            lin.bias.copy_(b0)
        cls = dict(sgd=torch.optim.SGD, adam=torch.optim.Adam, adamw=torch.optim.AdamW)[name]
        opt = cls(lin.parameters(), **cfg)
        trace = []
        for _ in range(5):
            opt.zero_grad()
            torch.nn.functional.mse_loss(lin(x), y).backward()
            opt.step()
            trace.append(dict(weight=t(lin.weight), bias=t(lin.bias)))
        cfg = dict(cfg)
        if "betas" in cfg:
            cfg["beta1"], cfg["beta2"] = cfg.pop("betas")
        out["runs"].append(dict(optimizer=name, options=cfg, trace=trace))

    lin = torch.nn.Linear(4, 3)
    with torch.no_grad():
        lin.weight.copy_(w0)
        lin.bias.copy_(b0)
    torch.nn.functional.mse_loss(lin(x), y).backward()
    norm = torch.nn.utils.clip_grad_norm_(lin.parameters(), 0.1)
    out["clip"] = dict(max_norm=0.1, norm=norm.item(), dweight=t(lin.weight.grad), dbias=t(lin.bias.grad))
    return out


def schedules():
    S = torch.optim.lr_scheduler

    def trace(make, n):
        opt = torch.optim.SGD([torch.nn.Parameter(torch.zeros(1))], lr=1.0)
        sched = make(opt)
        lrs = []
        for _ in range(n):
            lrs.append(opt.param_groups[0]["lr"])
            opt.step()
            sched.step()
        return lrs

    return {
        "linear_warmup": dict(iters=10, start_factor=0.001,
                              lr=trace(lambda o: S.LinearLR(o, start_factor=0.001, total_iters=10), 15)),
        "step_decay": dict(milestones=[16, 22], gamma=0.1,
                           lr=trace(lambda o: S.MultiStepLR(o, milestones=[16, 22], gamma=0.1), 24)),
        "cosine": dict(total=20, min_factor=0.05,
                       lr=trace(lambda o: S.CosineAnnealingLR(o, T_max=20, eta_min=0.05), 21)),
        "warmup_then_cosine": dict(warmup=5, start_factor=0.01, total=15, lr=trace(
            lambda o: S.SequentialLR(o, [S.LinearLR(o, start_factor=0.01, total_iters=5),
                                         S.CosineAnnealingLR(o, T_max=15)], milestones=[5]), 20)),
        "warmup_times_step": dict(warmup=4, start_factor=0.1, milestones=[6, 9], gamma=0.1, lr=trace(
            lambda o: S.ChainedScheduler([S.LinearLR(o, start_factor=0.1, total_iters=4),
                                          S.MultiStepLR(o, milestones=[6, 9], gamma=0.1)]), 12)),
    }


def close(a, b, path="$"):
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(close(a[k], b[k], f"{path}.{k}") for k in a)
    if isinstance(a, list):
        return len(a) == len(b) and all(close(u, v, f"{path}[{i}]") for i, (u, v) in enumerate(zip(a, b)))
    if isinstance(a, float) or isinstance(b, float):
        ok = math.isclose(a, b, rel_tol=1e-6, abs_tol=1e-6)
        if not ok:
            print(f"differs at {path}: {a} vs {b}")
        return ok
    return a == b


def main():
    check = "--check" in sys.argv[1:]
    torch.set_num_threads(1)
    warnings.filterwarnings("ignore", message="The epoch parameter")  # SequentialLR calls step(0)
    files = {"layers.json": layers(), "losses.json": losses(), "optim.json": optim(), "schedules.json": schedules()}
    OUT.mkdir(parents=True, exist_ok=True)
    ok = True
    for name, data in files.items():
        path = OUT / name
        if check:
            same = close(json.loads(path.read_text()), json.loads(json.dumps(data)))
            print(f"{name}: {'reproduced' if same else 'DIFFERS'}")
            ok = ok and same
        else:
            path.write_text(json.dumps(data, indent=1) + "\n")
            print(f"wrote {path.relative_to(ROOT)} ({path.stat().st_size} bytes)")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
