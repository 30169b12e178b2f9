#!/usr/bin/python3
"""Fixtures for r4d's CNN tests (tests/cnn/conv.cpp, tests/cnn/resnet.cpp), from torch/torchvision.

Run with Debian's torch 1.13 / torchvision 0.14 (no downloads; weights=None + manual_seed):
    /usr/bin/python3 tools/torch/make_cnn_fixtures.py [--out DIR] [--full]

Writes safetensors files (written here with json + struct + numpy). Feature maps are stored
channels-last {N, H, W, C} as r4d computes them; weights keep PyTorch's names and shapes.
BatchNorm running statistics and affines are randomised (a fresh torchvision model has mean 0,
var 1, which would not test the fold). Weights of the committed files are stored as F16 (and
the reference outputs computed with those rounded weights) to keep the files small.

  conv_autograd.safetensors     one Conv2d (stride 2, pad 2, dilation 2, bias) and one
                                BatchNorm2d in training mode: outputs and autograd gradients
  resnet18_stem_layer1.safetensors  torchvision resnet18 truncated after layer1, eval mode,
                                input 1x3x64x96, maps of the stem and layer1
  tiny_bottleneck.safetensors   torchvision Bottleneck blocks [2,1,1,1], base width 8, 4 input
                                channels (RGB + depth): eval maps of every stage, and a training
                                step (train-mode output, input and weight gradients, updated
                                running statistics)
--full adds (into --out, not committed: 45 MB / 34 MB)
  resnet18_full.safetensors     full resnet18 trunk (to layer4), eval mode, F32
  resnet50_layer3.safetensors   resnet50 to layer3, eval mode, F32
"""
import argparse
import json
import os
import struct

import numpy as np
import torch
import torch.nn as nn
import torchvision
from torchvision.models.resnet import Bottleneck

MEAN = [0.485, 0.456, 0.406]
STD = [0.229, 0.224, 0.225]
DEPTH_SCALE = 80.0


def write_safetensors(path, tensors):
    """tensors: name -> numpy array (float16, float32 or int64)."""
    dtypes = {np.dtype("float16"): "F16", np.dtype("float32"): "F32", np.dtype("int64"): "I64"}
    header, blobs, offset = {}, [], 0
    for name in sorted(tensors):
        a = np.ascontiguousarray(tensors[name])
        data = a.tobytes()
        header[name] = {"dtype": dtypes[a.dtype], "shape": list(a.shape), "data_offsets": [offset, offset + len(data)]}
        blobs.append(data)
        offset += len(data)
    header["__metadata__"] = {"generator": "tools/torch/make_cnn_fixtures.py", "torch": torch.__version__}
    text = json.dumps(header, separators=(",", ":"))
    text += " " * (-len(text) % 8)
    with open(path, "wb") as f:
        f.write(struct.pack("<Q", len(text)))
        f.write(text.encode())
        for b in blobs:
            f.write(b)
    print(f"wrote {path} ({os.path.getsize(path) / 1e3:.0f} kB)")


def nhwc(t):
    return t.detach().permute(0, 2, 3, 1).contiguous().numpy().astype(np.float32)


def randomise_batchnorm(model, gen):
    for m in model.modules():
        if isinstance(m, nn.BatchNorm2d):
            c = m.num_features
            m.weight.data = torch.rand(c, generator=gen) + 0.5
            m.bias.data = torch.randn(c, generator=gen) * 0.1
            m.running_mean.data = torch.randn(c, generator=gen) * 0.1
            m.running_var.data = torch.rand(c, generator=gen) + 0.5


def round_to_half(model):
    with torch.no_grad():
        for t in list(model.parameters()) + [b for b in model.buffers() if b.is_floating_point()]:
            t.copy_(t.half().float())


def state_tensors(model, keep, half):
    out = {}
    for name, t in model.state_dict().items():
        if not keep(name):
            continue
        a = t.detach().numpy()
        out[name] = a.astype(np.float16 if half else np.float32) if a.dtype == np.float32 else a.astype(np.int64)
    return out


def normalize(x):
    c = x.shape[1]
    mean = torch.tensor([MEAN[i] if i < 3 else 0.0 for i in range(c)]).view(1, c, 1, 1)
    std = torch.tensor([STD[i] if i < 3 else DEPTH_SCALE for i in range(c)]).view(1, c, 1, 1)
    return (x - mean) / std


def stages(model, x, last):
    """Maps after the stem (maxpool) and after each layer up to `last`."""
    t = model.maxpool(model.relu(model.bn1(model.conv1(normalize(x)))))
    maps = [t]
    for s in range(1, last + 1):
        t = getattr(model, f"layer{s}")(t)
        maps.append(t)
    return maps


def conv_autograd(out):
    torch.manual_seed(1)
    conv = nn.Conv2d(3, 4, 3, stride=2, padding=2, dilation=2, bias=True)
    x = torch.randn(2, 3, 9, 11, requires_grad=True)
    y = conv(x)
    g = torch.randn_like(y)
    (y * g).sum().backward()
    bn = nn.BatchNorm2d(5)
    with torch.no_grad():
        bn.weight.uniform_(0.5, 1.5)
        bn.bias.normal_(0, 0.5)
    bx = (torch.randn(2, 5, 4, 6) * 2 + 1).requires_grad_(True)
    bn.train()
    by = bn(bx)
    bg = torch.randn_like(by)
    (by * bg).sum().backward()
    write_safetensors(os.path.join(out, "conv_autograd.safetensors"), {
        "conv.weight": conv.weight.detach().numpy(), "conv.bias": conv.bias.detach().numpy(),
        "conv.x": nhwc(x), "conv.y": nhwc(y), "conv.grad_y": nhwc(g), "conv.grad_x": nhwc(x.grad),
        "conv.grad_weight": conv.weight.grad.numpy(), "conv.grad_bias": conv.bias.grad.numpy(),
        "bn.weight": bn.weight.detach().numpy(), "bn.bias": bn.bias.detach().numpy(),
        "bn.x": nhwc(bx), "bn.y": nhwc(by), "bn.grad_y": nhwc(bg), "bn.grad_x": nhwc(bx.grad),
        "bn.grad_weight": bn.weight.grad.numpy(), "bn.grad_bias": bn.bias.grad.numpy(),
        "bn.running_mean": bn.running_mean.numpy(), "bn.running_var": bn.running_var.numpy(),
    })


def trunk_fixture(path, model, last, x, half):
    gen = torch.Generator().manual_seed(2)
    randomise_batchnorm(model, gen)
    if half:
        round_to_half(model)
    model.eval()
    with torch.no_grad():
        maps = stages(model, x, last)
    keep = lambda n: n.startswith(("conv1.", "bn1.")) or any(n.startswith(f"layer{s}.") for s in range(1, last + 1))
    t = state_tensors(model, keep, half)
    t["fixture.input"] = nhwc(x)
    for s, m in enumerate(maps):
        t[f"fixture.stage{s}"] = nhwc(m)
    write_safetensors(path, t)


class TinyBottleneckNet(nn.Module):
    """torchvision's ResNet layout with Bottleneck blocks at base width `base` (r4d's `width`)."""

    def __init__(self, blocks, base, in_channels):
        super().__init__()
        self.conv1 = nn.Conv2d(in_channels, base, 7, 2, 3, bias=False)
        self.bn1 = nn.BatchNorm2d(base)
        self.relu = nn.ReLU(inplace=True)
        self.maxpool = nn.MaxPool2d(3, 2, 1)
        inplanes = base
        for s, n in enumerate(blocks):
            planes, stride = base << s, 1 if s == 0 else 2
            layers = []
            for b in range(n):
                down = None
                if b == 0 and (stride != 1 or inplanes != planes * 4):
                    down = nn.Sequential(nn.Conv2d(inplanes, planes * 4, 1, stride, bias=False),
                                         nn.BatchNorm2d(planes * 4))
                layers.append(Bottleneck(inplanes, planes, stride if b == 0 else 1, down))
                inplanes = planes * 4
            setattr(self, f"layer{s + 1}", nn.Sequential(*layers))
        for m in self.modules():
            if isinstance(m, nn.Conv2d):
                nn.init.kaiming_normal_(m.weight, mode="fan_out", nonlinearity="relu")


def tiny_bottleneck(out):
    torch.manual_seed(3)
    model = TinyBottleneckNet([2, 1, 1, 1], 8, 4)
    gen = torch.Generator().manual_seed(4)
    randomise_batchnorm(model, gen)
    round_to_half(model)
    x = torch.rand(2, 4, 32, 48, generator=gen)
    x[:, 3] *= DEPTH_SCALE
    t = state_tensors(model, lambda n: True, half=True)
    t["fixture.input"] = nhwc(x)
    model.eval()
    with torch.no_grad():
        for s, m in enumerate(stages(model, x, 4)):
            t[f"fixture.stage{s}"] = nhwc(m)
    # One training step: batch statistics, gradients, running-average updates.
    model.train()
    xg = x.clone().requires_grad_(True)
    y = stages(model, xg, 4)[-1]
    g = torch.randn(y.shape, generator=gen)
    (y * g).sum().backward()
    t["fixture.train_output"] = nhwc(y)
    t["fixture.train_grad_output"] = nhwc(g)
    t["fixture.train_grad_input"] = nhwc(xg.grad)
    for name in ["conv1.weight", "bn1.weight", "layer1.0.conv2.weight", "layer1.1.bn3.bias",
                 "layer3.0.downsample.0.weight", "layer4.0.conv3.weight"]:
        t["fixture.grad." + name] = dict(model.named_parameters())[name].grad.numpy().astype(np.float32)
    for name in ["bn1.running_mean", "bn1.running_var", "layer4.0.bn3.running_var"]:
        t["fixture.after." + name] = model.state_dict()[name].numpy().astype(np.float32)
    write_safetensors(os.path.join(out, "tiny_bottleneck.safetensors"), t)


def main():
    here = os.path.dirname(os.path.abspath(__file__))
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default=os.path.join(here, "..", "..", "tests", "fixtures", "cnn"))
    ap.add_argument("--full", action="store_true", help="also the full ResNet-18 and ResNet-50 (layer3) files")
    args = ap.parse_args()
    os.makedirs(args.out, exist_ok=True)
    torch.set_num_threads(1)

    conv_autograd(args.out)
    torch.manual_seed(0)
    x = torch.rand(1, 3, 64, 96, generator=torch.Generator().manual_seed(5))
    trunk_fixture(os.path.join(args.out, "resnet18_stem_layer1.safetensors"),
                  torchvision.models.resnet18(weights=None), 1, x, half=True)
    tiny_bottleneck(args.out)
    if args.full:
        torch.manual_seed(0)
        trunk_fixture(os.path.join(args.out, "resnet18_full.safetensors"),
                      torchvision.models.resnet18(weights=None), 4, x, half=False)
        torch.manual_seed(0)
        trunk_fixture(os.path.join(args.out, "resnet50_layer3.safetensors"),
                      torchvision.models.resnet50(weights=None), 3, x, half=False)


if __name__ == "__main__":
    main()
