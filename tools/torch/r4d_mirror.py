#!/usr/bin/python3
"""r4d's estimator in PyTorch: the parity oracle, the speed peer, and the way to train at scale.

Run with Debian's torch 1.13 / torchvision 0.14 (/usr/bin/python3). The module mirrors
r4d::Estimator (include/r4d/estimator/estimator.hpp) for the compositions of the paper:

    R4D          nodes<RoiEmbedding<D>>, edges<SharedReference, UnionEmbedding<D>, GeoDistance<G>>,
                 fusion::Attention<2, H>, heads<AbsoluteHead, RelativeHead>
    R4D-NA       the same with fusion::Mean
    target-only  nodes<RoiEmbedding<D>>, edges<>, fusion::Mean, heads<AbsoluteHead>
    R4D-Laplace  R4D with heads<LaplaceHead, RelativeHead>: the distance and its spread

with EXACTLY r4d's parameter names (backbone.*, nodes.<i>.*, edges.<i>.* -- SharedReference takes
an index without parameters --, fusion.*, heads.absolute.* / heads.relative.*), so that
`export_safetensors(model, path)` writes a file r4d's Estimator::load accepts (the metadata
carries r4d's signature string) and `load_safetensors(model, path)` reads one r4d saved. The
export also writes the parity sample (include/r4d/estimator/parity_sample.hpp): a small frame and
the mirror's predictions for it, which r4d's load re-runs, so a model trained here checks itself
when C++ loads it.

Written as a PyTorch user would: the frames of a batch go through the backbone together, every
box of the batch through torchvision.ops.roi_align in one call, the ROI FCs as one matmul per
weight matrix, and each target's pairs as one row of a padded [targets, K, width] tensor with a
mask (masked mean and masked softmax over K).

Semantics that matter for parity (all as r4d):
  - reference selection: the max_refs references whose box centres are nearest in pixels (stable);
  - ROI crops: roi_align 7x7, aligned=True, sampling_ratio=2, spatial_scale=1/stride, flattened
    channels-last (ph, pw, c) before the FC;
  - the head input is [target embedding | fused reference parts]; a target without references
    gets zeros there; distances are network units x 100 m, clamped to >= 1 m.

Commands:
  r4d_mirror.py train [--kitti ROOT | --synthetic N] [--preset tiny-r4d] [--out model.safetensors]
      training under torchrun / torch.distributed (DistributedDataParallel, gloo on CPU):
        torchrun --standalone --nproc_per_node=2 tools/torch/r4d_mirror.py train --synthetic 16 --steps 4
  r4d_mirror.py signature --preset paper-r4d     prints r4d's signature string of a preset
"""
import argparse
import dataclasses
import json
import math
import os
import struct
import sys

import numpy as np
import torch
import torch.nn as nn
import torch.nn.functional as F
import torchvision
from torchvision.models.resnet import BasicBlock, Bottleneck

KIND_COUNT = 4  # r4d::reference_kind_count: lidar, radar, map, other
KINDS = {"lidar": 0, "radar": 1, "map": 2, "other": 3}
IMAGENET_MEAN = (0.485, 0.456, 0.406)
IMAGENET_STD = (0.229, 0.224, 0.225)


# ---- configuration ------------------------------------------------------------------------------
@dataclasses.dataclass
class Config:
    """One r4d composition. edges: a list of "shared", ("union", D, pool), ("geo", D)."""
    depth: int = 18                 # backbone::ResNet<depth>
    width: float = 1.0              # ResNetConfig::width
    last_stage: int = 3             # ResNetConfig::last_stage
    in_channels: int = 3
    node_dim: int = 64              # RoiEmbedding<node_dim, node_pool>
    node_pool: int = 7
    edges: tuple = ("shared", ("union", 64, 7), ("geo", 64))
    fusion: tuple = ("attention", 2, 64)  # or ("mean",) or ("nearest",)
    absolute_hidden: int = 256      # 0: no absolute head
    relative_hidden: int = 256      # 0: no relative head
    distance_scale: float = 100.0
    min_distance: float = 1.0
    max_refs: int = 50
    relative_inference: bool = False  # heads<RelativeHead, AbsoluteHead>: the relative head predicts
    laplace: bool = False           # the absolute head is LaplaceHead<absolute_hidden> (a spread too)
    depth_scale: float = 80.0       # ResNetConfig::depth_scale (4-channel input)

    def signature(self):
        """r4d's Estimator::signature() of this composition (checked by Estimator::load)."""
        nodes = f"RoiEmbedding<{self.node_dim},{self.node_pool}>"
        edges = []
        for e in self.edges:
            if e == "shared":
                edges.append("SharedReference")
            elif e[0] == "union":
                edges.append(f"UnionEmbedding<{e[1]},{e[2]}>")
            else:
                edges.append(f"GeoDistance<{e[1]}>")
        fusion = {"mean": "Mean", "nearest": "Nearest"}.get(self.fusion[0]) or \
            f"Attention<{self.fusion[1]},{self.fusion[2]}>"
        first = f"LaplaceHead<{self.absolute_hidden},log>" if self.laplace else f"AbsoluteHead<{self.absolute_hidden}>"
        heads = ([first] if self.absolute_hidden else []) + \
                ([f"RelativeHead<{self.relative_hidden}>"] if self.relative_hidden else [])
        if self.relative_inference:  # the first head of heads<...> predicts the distance
            heads.reverse()
        # std::to_string(double) prints "%f".
        backbone = f"ResNet<{self.depth}>(in={self.in_channels},width={self.width:f},stage={self.last_stage})"
        return (f"Estimator<{backbone},nodes<{nodes}>,edges<{','.join(edges)}>,{fusion},"
                f"heads<{','.join(heads)}>>")


def preset(name):
    """The paper's head on ResNet-50 layer3 and its ablations; tiny-* are the parity fixtures'."""
    paper = Config(depth=50, width=1.0, last_stage=3, node_dim=1024,
                   edges=("shared", ("union", 1024, 7), ("geo", 256)), fusion=("attention", 2, 256))
    tiny = Config(depth=18, width=0.0625, last_stage=2, node_dim=16,
                  edges=("shared", ("union", 16, 7), ("geo", 16)), fusion=("attention", 2, 16),
                  absolute_hidden=16, relative_hidden=16)
    table = {
        "paper-r4d": paper,
        "paper-r4d-na": dataclasses.replace(paper, fusion=("mean",)),
        "paper-target-only": dataclasses.replace(paper, edges=(), fusion=("mean",), relative_hidden=0),
        "tiny-r4d": tiny,
        "tiny-r4d-na": dataclasses.replace(tiny, fusion=("mean",)),
        "tiny-target-only": dataclasses.replace(tiny, edges=(), fusion=("mean",), relative_hidden=0),
        "tiny-r4d-laplace": dataclasses.replace(tiny, laplace=True),
    }
    if name not in table:
        raise ValueError(f"unknown preset '{name}'; known: {', '.join(table)}")
    return table[name]


# ---- frames and the graph -----------------------------------------------------------------------
@dataclasses.dataclass
class Frame:
    """r4d::Frame: boxes are (x1, y1, x2, y2) in pixels; image {H, W, 3} float in [0, 1]."""
    width: int
    height: int
    image: np.ndarray
    targets: list                  # [(box, distance or None)]
    references: list               # [(box, distance, kind, confidence)]
    id: str = ""
    depth: np.ndarray = None       # {H, W} metres, 0 = none (4-channel backbones)


def centre(b):
    return 0.5 * (b[0] + b[2]), 0.5 * (b[1] + b[3])


def build_graph(frames, max_refs):
    """graph::build: each target linked to its max_refs nearest references (box centres, pixels)."""
    g = dict(target_box=[], target_frame=[], ref_box=[], ref_frame=[], ref_distance=[], ref_kind=[],
             pair_target=[], pair_ref=[], offsets=[0])
    for fi, f in enumerate(frames):
        base = len(g["ref_box"])
        for box, dist, kind, _conf in f.references:
            g["ref_box"].append(box)
            g["ref_frame"].append(fi)
            g["ref_distance"].append(float(dist))
            g["ref_kind"].append(KINDS[kind] if isinstance(kind, str) else int(kind))
        for box, _dist in f.targets:
            t = len(g["target_box"])
            g["target_box"].append(box)
            g["target_frame"].append(fi)
            tx, ty = centre(box)

            def d2(j):
                rx, ry = centre(f.references[j][0])
                return (rx - tx) ** 2 + (ry - ty) ** 2
            order = sorted(range(len(f.references)), key=d2)  # Python's sort is stable
            for j in order[:max_refs]:
                g["pair_target"].append(t)
                g["pair_ref"].append(base + j)
            g["offsets"].append(len(g["pair_target"]))
    return g


def geo_features(g, frames, scale):
    """graph::geo_features (computed in double, as r4d does, then float32)."""
    rows = []
    for t, r in zip(g["pair_target"], g["pair_ref"]):
        tb, rb = g["target_box"][t], g["ref_box"][r]
        f = frames[g["target_frame"][t]]
        W, H = float(f.width), float(f.height)
        (tx, ty), (rx, ry) = centre(tb), centre(rb)
        tw, th, rw, rh = tb[2] - tb[0], tb[3] - tb[1], rb[2] - rb[0], rb[3] - rb[1]
        v = [tx / W, ty / H, rx / W, ry / H, (rx - tx) / W, (ry - ty) / H, tw / W, th / H, rw / W, rh / H,
             math.log(th / rh), math.log(tw / rw), g["ref_distance"][r] / scale]
        v += [1.0 if g["ref_kind"][r] == k else 0.0 for k in range(KIND_COUNT)]
        rows.append(v)
    return torch.tensor(np.asarray(rows, dtype=np.float64).reshape(-1, 13 + KIND_COUNT), dtype=torch.float32)


def union_box(a, b):
    return (min(a[0], b[0]), min(a[1], b[1]), max(a[2], b[2]), max(a[3], b[3]))


# ---- components ---------------------------------------------------------------------------------
class Block(nn.Module):
    """nn::MLP block: Linear -> LayerNorm -> ReLU, or a bare Linear (last block of a head)."""

    def __init__(self, i, o, bare=False):
        super().__init__()
        self.linear = nn.Linear(i, o)
        self.norm = None if bare else nn.LayerNorm(o)

    def forward(self, x):
        x = self.linear(x)
        return x if self.norm is None else F.relu(self.norm(x))


class MLP(nn.Module):
    """nn::MLP: parameter names layers.<i>.linear.*, layers.<i>.norm.*."""

    def __init__(self, widths, last_bare=False):
        super().__init__()
        n = len(widths) - 1
        self.layers = nn.ModuleList(Block(widths[i], widths[i + 1], last_bare and i == n - 1) for i in range(n))

    def forward(self, x):
        for layer in self.layers:
            x = layer(x)
        return x


class ResNetTrunk(nn.Module):
    """backbone::ResNet<depth> (torchvision's blocks and names, width multiplier, stops at last_stage)."""

    def __init__(self, cfg):
        super().__init__()
        block = Bottleneck if cfg.depth >= 50 else BasicBlock
        layers = {18: [2, 2, 2, 2], 34: [3, 4, 6, 3], 50: [3, 4, 6, 3], 101: [3, 4, 23, 3]}[cfg.depth]
        base = max(1, int(round(64 * cfg.width)))
        self.conv1 = nn.Conv2d(cfg.in_channels, base, 7, 2, 3, bias=False)
        self.bn1 = nn.BatchNorm2d(base)
        self.relu = nn.ReLU(inplace=True)
        self.maxpool = nn.MaxPool2d(3, 2, 1)
        inplanes = base
        for s in range(cfg.last_stage):
            planes, blocks = base << s, []
            for b in range(layers[s]):
                stride = 2 if b == 0 and s > 0 else 1
                down = None
                if stride != 1 or inplanes != planes * block.expansion:
                    down = nn.Sequential(nn.Conv2d(inplanes, planes * block.expansion, 1, stride, bias=False),
                                         nn.BatchNorm2d(planes * block.expansion))
                blocks.append(block(inplanes, planes, stride, down))
                inplanes = planes * block.expansion
            setattr(self, f"layer{s + 1}", nn.Sequential(*blocks))
        self.stages = cfg.last_stage
        self.out_channels = inplanes
        self.stride = 4 if cfg.last_stage <= 1 else 4 << (cfg.last_stage - 1)
        c = cfg.in_channels
        mean = list(IMAGENET_MEAN[:c]) + [0.0] * max(0, c - 3)
        std = list(IMAGENET_STD[:c]) + [cfg.depth_scale] * max(0, c - 3)
        # ImageNet normalisation inside, as r4d's trunk (not in the state dict).
        self.register_buffer("mean", torch.tensor(mean).view(1, c, 1, 1), persistent=False)
        self.register_buffer("std", torch.tensor(std).view(1, c, 1, 1), persistent=False)

    def forward(self, x):
        x = self.maxpool(self.relu(self.bn1(self.conv1((x - self.mean) / self.std))))
        for s in range(self.stages):
            x = getattr(self, f"layer{s + 1}")(x)
        return x


class RoiFc(nn.Module):
    """RoiEmbedding / UnionEmbedding: roi_align -> channels-last flatten -> fc -> ReLU."""

    def __init__(self, channels, stride, dim, pool):
        super().__init__()
        self.fc = nn.Linear(pool * pool * channels, dim)
        self.pool, self.scale = pool, 1.0 / stride

    def forward(self, features, rois):
        crops = torchvision.ops.roi_align(features, rois, (self.pool, self.pool), spatial_scale=self.scale,
                                          sampling_ratio=2, aligned=True)
        # r4d's FC reads (ph, pw, c) crops: flatten channels-last.
        return F.relu(self.fc(crops.permute(0, 2, 3, 1).flatten(1)))


class SharedReference(nn.Module):
    """The reference's node embedding as a pair part (no parameters of its own)."""


class GeoDistance(nn.Module):
    def __init__(self, dim):
        super().__init__()
        self.mlp = MLP([13 + KIND_COUNT, dim, dim, dim])

    def forward(self, x):
        return self.mlp(x)


def masked_mean(h, mask):
    """Mean over K of [T, K, d] rows where mask; an empty set gives zeros."""
    count = mask.sum(1, keepdim=True).clamp(min=1).unsqueeze(-1)
    return (h * mask.unsqueeze(-1)).sum(1, keepdim=True) / count


class Attention(nn.Module):
    """fusion::Attention<L, Hidden>: VectorNet subgraph, one score per pair, softmax over a target's pairs."""

    def __init__(self, layers, hidden, pair_width):
        super().__init__()
        self.subgraph = nn.ModuleList(Block(pair_width if l == 0 else 2 * hidden, hidden) for l in range(layers))
        self.score = nn.Linear(2 * hidden, 1)

    def weights(self, pairs, mask):
        x = pairs
        for layer in self.subgraph:
            h = layer(x)
            x = torch.cat([h, masked_mean(h, mask).expand_as(h)], -1)
        s = self.score(x).squeeze(-1).masked_fill(~mask, float("-inf"))
        return torch.softmax(s, 1).nan_to_num(0.0)  # a target without pairs: all weights 0


class FixedFusion(nn.Module):
    """fusion::Mean (1/n per pair) and fusion::Nearest (the first, nearest pair)."""

    def __init__(self, kind):
        super().__init__()
        self.kind = kind

    def weights(self, pairs, mask):
        m = mask.float()
        if self.kind == "mean":
            return m / m.sum(1, keepdim=True).clamp(min=1)
        w = torch.zeros_like(m)
        w[:, :1] = m[:, :1]
        return w


class HeadMlp(nn.Module):
    def __init__(self, width, hidden):
        super().__init__()
        self.mlp = MLP([width, hidden, hidden, 1], last_bare=True)

    def forward(self, x):
        return self.mlp(x).squeeze(-1)


class LaplaceHead(nn.Module):
    """LaplaceHead: the distance mu (as HeadMlp) and s, the Laplace scale
    b = max(mu, 0.1) exp(clamp(s, -15, 15)) + 1e-3 (network units: a share of the distance), and the
    calibration buffer: [below factor, power, exponent, above factor, power, exponent, tail], each side's
    scale d factor (b / d)^power (d / 50 m)^exponent (SpreadCalibration)."""
    MIN_SCALE = 1e-3
    MIN_DISTANCE = 0.1

    def __init__(self, width, hidden):
        super().__init__()
        self.mlp = MLP([width, hidden, hidden, 1], last_bare=True)
        self.spread = MLP([width, hidden, hidden, 1], last_bare=True)
        self.register_buffer("calibration", torch.tensor([[1.0, 1.0, 0.0, 1.0, 1.0, 0.0, 1.0]]))

    def forward(self, x):
        return self.mlp(x).squeeze(-1)

    def scale(self, x, mu):
        """b of every row (network units, before the calibration); mu the distance, held fixed."""
        return mu.detach().clamp(min=self.MIN_DISTANCE) * torch.exp(self.spread(x).squeeze(-1).clamp(-15, 15)) \
            + self.MIN_SCALE

    def calibrated(self, d, b):
        """(below, above, tail) of a distance d and a raw spread b, both metres."""
        c = [float(v) for v in self.calibration.reshape(-1)]
        side = lambda f, p, e: d * f * (b / d) ** p * (d / 50.0) ** e
        return side(*c[0:3]), side(*c[3:6]), c[6]


# ---- the estimator ------------------------------------------------------------------------------
class Estimator(nn.Module):
    def __init__(self, cfg):
        super().__init__()
        self.cfg = cfg
        self.backbone = ResNetTrunk(cfg)
        c, s = self.backbone.out_channels, self.backbone.stride
        self.nodes = nn.ModuleList([RoiFc(c, s, cfg.node_dim, cfg.node_pool)])
        edges, ref_width = [], 0
        for e in cfg.edges:
            if e == "shared":
                edges.append(SharedReference())
                ref_width += cfg.node_dim
            elif e[0] == "union":
                edges.append(RoiFc(c, s, e[1], e[2]))
                ref_width += e[1]
            else:
                edges.append(GeoDistance(e[1]))
                ref_width += e[1]
        self.edges = nn.ModuleList(edges)
        self.node_width, self.ref_width = cfg.node_dim, ref_width
        width = cfg.node_dim + ref_width
        self.fusion = Attention(cfg.fusion[1], cfg.fusion[2], width) if cfg.fusion[0] == "attention" \
            else FixedFusion(cfg.fusion[0])
        heads = {}
        if cfg.absolute_hidden:
            heads["laplace" if cfg.laplace else "absolute"] = (LaplaceHead if cfg.laplace else HeadMlp)(
                width, cfg.absolute_hidden)
        if cfg.relative_hidden:
            heads["relative"] = HeadMlp(width, cfg.relative_hidden)
        self.heads = nn.ModuleDict(heads)

    def images(self, frames):
        """{N, C, H, W}: RGB and, for 4 channels, depth / distance_scale (as r4d stacks them)."""
        chans = []
        for f in frames:
            x = torch.from_numpy(np.ascontiguousarray(f.image[..., :3], dtype=np.float32)).permute(2, 0, 1)
            if self.cfg.in_channels == 4:
                d = torch.from_numpy(np.asarray(f.depth, dtype=np.float32)).reshape(1, f.height, f.width)
                x = torch.cat([x, d / self.cfg.distance_scale])
            chans.append(x)
        return torch.stack(chans)

    def forward(self, frames, features=None):
        """Returns a dict of network-unit outputs for a batch of frames (one image size):
        absolute [T], relative [P], weights [P], the graph, and the padded layout."""
        g = build_graph(frames, self.cfg.max_refs if self.edges else 0)
        T, P = len(g["target_box"]), len(g["pair_target"])
        if features is None:
            features = self.backbone(self.images(frames))
        shared = any(isinstance(e, SharedReference) for e in self.edges)
        node_boxes = g["target_box"] + (g["ref_box"] if shared else [])
        node_frames = g["target_frame"] + (g["ref_frame"] if shared else [])
        node = self.nodes[0](features, rois(node_boxes, node_frames))
        target = node[:T]
        pt = torch.tensor(g["pair_target"], dtype=torch.long)
        pr = torch.tensor(g["pair_ref"], dtype=torch.long)
        parts = [target[pt]]
        for e in self.edges:
            if isinstance(e, SharedReference):
                parts.append(node[T:][pr])
            elif isinstance(e, RoiFc):
                boxes = [union_box(g["target_box"][t], g["ref_box"][r]) for t, r in zip(g["pair_target"], g["pair_ref"])]
                parts.append(e(features, rois(boxes, [g["target_frame"][t] for t in g["pair_target"]])))
            else:
                parts.append(e(geo_features(g, frames, self.cfg.distance_scale)))
        pairs = torch.cat(parts, 1)
        out = {"graph": g}
        if self.edges:
            # Padded per-target layout [T, K, width] with a mask.
            sizes = [g["offsets"][t + 1] - g["offsets"][t] for t in range(T)]
            K = max(sizes + [0])
            mask = torch.arange(K).unsqueeze(0) < torch.tensor(sizes).unsqueeze(1)
            padded = pairs.new_zeros(T, K, pairs.shape[1])
            padded[mask] = pairs  # pairs are grouped by target, in order: row-major mask order
            w = self.fusion.weights(padded, mask) if K > 0 else padded.new_zeros(T, 0)
            fused = (w.unsqueeze(-1) * padded).sum(1)
            head_in = torch.cat([target, fused[:, self.node_width:]], 1)
            out["weights"] = w[mask]
        else:
            head_in = target
            out["weights"] = target.new_zeros(0)
        if "absolute" in self.heads:
            out["absolute"] = self.heads["absolute"](head_in)
        if "laplace" in self.heads:
            out["absolute"] = self.heads["laplace"](head_in)
            out["scale"] = self.heads["laplace"].scale(head_in.detach(), out["absolute"])  # moves no embedding
        if "relative" in self.heads:
            out["relative"] = self.heads["relative"](pairs)
        return out

    @torch.no_grad()
    def predict(self, frames):
        """Estimator::predict: per frame, per target {distance (m), references, weights, relative (m), spread (m)}."""
        was = self.training
        self.eval()
        out = self(frames)
        self.train(was)
        g, scale = out["graph"], self.cfg.distance_scale
        ref_base = np.cumsum([0] + [len(f.references) for f in frames])
        result = [[] for _ in frames]
        for t in range(len(g["target_box"])):
            fi = g["target_frame"][t]
            q = range(g["offsets"][t], g["offsets"][t + 1])
            rel = [float(out["relative"][i]) * scale for i in q] if "relative" in out else []
            w = [float(out["weights"][i]) for i in q]
            if "absolute" in out and not (self.cfg.relative_inference and rel):
                d = float(out["absolute"][t]) * scale
            else:
                if not rel:
                    raise ValueError(f"target {t}: a relative-distance estimator needs at least one reference")
                d = sum(wi * (g["ref_distance"][g["pair_ref"][i]] + ri) for wi, i, ri in zip(w, q, rel))
            d = max(self.cfg.min_distance, d)
            sides = self.heads["laplace"].calibrated(d, float(out["scale"][t]) * scale) if "scale" in out else None
            result[fi].append({"distance": d,
                               "references": [g["pair_ref"][i] - int(ref_base[fi]) for i in q],
                               "weights": w, "relative": rel, "spread": (sides[0] + sides[1]) / 2 if sides else 0.0,
                               **({"spread_sides": list(sides)} if sides else {})})
        return result


def rois(boxes, frames):
    """torchvision's [K, 5] roi rows (batch index, x1, y1, x2, y2), float32 as r4d's RoiBox."""
    a = np.asarray([[fi, *b] for b, fi in zip(boxes, frames)], dtype=np.float64).reshape(-1, 5)
    return torch.tensor(a.astype(np.float32))


def smooth_l1(x, y, beta):
    return F.smooth_l1_loss(x, y, beta=beta) if x.numel() else x.sum()


def loss_of(model, frames, beta=0.05, features=None):
    """Estimator::train_step's loss: SmoothL1 (beta in network units) on absolute and relative outputs,
    and LaplaceHead's likelihood of the residual, |y - mu| / b + ln b, with mu and the head input detached.
    features: the backbone's map of these frames, if the caller ran it (bf16 autocast on the trunk alone)."""
    out = model(frames, features)
    g, scale = out["graph"], getattr(model, "module", model).cfg.distance_scale  # model may be a DDP wrapper
    label = torch.tensor([d for f in frames for _, d in f.targets], dtype=torch.float32) / scale
    loss = 0
    if "absolute" in out:
        loss = loss + smooth_l1(out["absolute"], label, beta)
    if "scale" in out:
        b = out["scale"]
        loss = loss + ((label - out["absolute"].detach()).abs() / b + b.log()).mean()
    if "relative" in out and g["pair_target"]:
        rel = label[torch.tensor(g["pair_target"])] - torch.tensor(
            [g["ref_distance"][r] for r in g["pair_ref"]], dtype=torch.float32) / scale
        loss = loss + smooth_l1(out["relative"], rel, beta)
    return loss


# ---- safetensors (json + struct + numpy: no safetensors package on Debian) ----------------------
def write_safetensors(path, tensors, metadata=None):
    """Writes F32 tensors in name order, header padded with spaces to 8 bytes (as r4d and the reference do)."""
    header, offset, blobs = {}, 0, []
    for name in sorted(tensors):
        a = np.ascontiguousarray(np.asarray(tensors[name], dtype="<f4"))
        header[name] = {"dtype": "F32", "shape": list(a.shape), "data_offsets": [offset, offset + a.nbytes]}
        offset += a.nbytes
        blobs.append(a.tobytes())
    if metadata:
        header["__metadata__"] = dict(metadata)
    text = json.dumps(header, separators=(",", ":")).encode()
    text += b" " * ((8 - len(text) % 8) % 8)
    tmp = path + ".tmp"
    with open(tmp, "wb") as f:
        f.write(struct.pack("<Q", len(text)))
        f.write(text)
        for b in blobs:
            f.write(b)
    os.replace(tmp, path)


def read_safetensors(path):
    """Returns ({name: float32 array}, metadata). Reads F32 (and F64/F16) tensors."""
    with open(path, "rb") as f:
        data = f.read()
    (n,) = struct.unpack("<Q", data[:8])
    header = json.loads(data[8:8 + n])
    meta = header.pop("__metadata__", {})
    dtypes = {"F32": "<f4", "F64": "<f8", "F16": "<f2", "U8": "u1", "I64": "<i8"}
    out = {}
    for name, info in header.items():
        b, e = info["data_offsets"]
        out[name] = np.frombuffer(data[8 + n + b:8 + n + e], dtype=dtypes[info["dtype"]]).reshape(info["shape"])
    return out, meta


def r4d_state(model):
    """The state dict under r4d's names (BatchNorm's num_batches_tracked is no r4d parameter)."""
    return {k: v.detach().cpu().numpy() for k, v in model.state_dict().items() if not k.endswith("num_batches_tracked")}


SAMPLE_CAMERA = [200.0, 0.0, 96.0, 0.0, 0.0, 200.0, 32.0, 0.0, 0.0, 0.0, 1.0, 0.0]


def sample_frame(cfg, seed=5):
    """The parity sample's frame: 3 far targets, 6 nearer references, a noise image (and depth for
    4 channels) on 192 x 64. Any frame will do: the file stores it (r4d's own is make_sample_frame)."""
    rng = np.random.default_rng(seed)
    W, H = 192, 64

    def box(lo, hi):
        w = float(rng.uniform(lo, hi))
        h = w * float(rng.uniform(0.6, 0.9))
        x, y = float(rng.uniform(0, W - w)), float(rng.uniform(20, H - h))
        return (x, y, x + w, y + h)
    targets = [(box(6, 16), None) for _ in range(3)]
    references = [(box(18, 40), float(rng.uniform(15, 70)), ["lidar", "radar", "map"][i % 3],
                   float(rng.uniform(0.5, 1.0))) for i in range(6)]
    image = rng.random((H, W, 3), dtype=np.float32)
    depth = None
    if cfg.in_channels == 4:
        depth = np.where(rng.random((H, W)) < 0.05, rng.uniform(5, 80, (H, W)), 0).astype(np.float32)
    return Frame(W, H, image, targets, references, "r4d.sample", depth)


def sample_entries(model):
    """The parity sample as r4d stores it: metadata "r4d.sample" (JSON) and the image tensors."""
    f = sample_frame(model.cfg)
    frame = {"id": f.id, "width": f.width, "height": f.height, "camera": SAMPLE_CAMERA,
             "targets": [{"box": list(b), "type": "Car"} for b, _ in f.targets],
             "references": [{"box": list(b), "distance": d, "kind": k, "confidence": c, "type": "Car"}
                            for b, d, k, c in f.references]}
    doc = {"version": 1, "frame": frame, "predictions": model.predict([f])[0]}
    tensors = {"r4d.sample.image": f.image}
    if f.depth is not None:
        tensors["r4d.sample.depth"] = f.depth.reshape(f.height, f.width, 1)
    return json.dumps(doc), tensors


def export_safetensors(model, path):
    """A file r4d's Estimator::load reads: every parameter and BatchNorm statistic, the signature, and
    the parity sample (r4d's load predicts it again and refuses the file if it comes out otherwise)."""
    sample, images = sample_entries(model)
    write_safetensors(path, {**r4d_state(model), **images},
                      {"r4d.signature": model.cfg.signature(), "r4d.format": "1", "r4d.sample": sample})


def load_safetensors(model, path):
    """Loads a file Estimator::save wrote (strict: the signature and every name must match)."""
    tensors, meta = read_safetensors(path)
    if meta.get("r4d.signature") != model.cfg.signature():
        raise ValueError(f"{path}: weights of '{meta.get('r4d.signature')}', model is '{model.cfg.signature()}'")
    state = model.state_dict()
    want = set(r4d_state(model))
    tensors = {k: v for k, v in tensors.items() if not k.startswith("r4d.sample.")}  # the parity sample's
    missing, unexpected = sorted(want - set(tensors)), sorted(set(tensors) - want)
    if missing or unexpected:
        raise ValueError(f"{path}: missing {missing}, unexpected {unexpected}")
    for k in want:
        if tuple(state[k].shape) != tuple(tensors[k].shape):
            raise ValueError(f"{path}: {k} has shape {tensors[k].shape}, model needs {tuple(state[k].shape)}")
        state[k] = torch.from_numpy(tensors[k].astype(np.float32).copy())
    model.load_state_dict(state)


# ---- data for training --------------------------------------------------------------------------
def synthetic_frames(n, seed, width=320, height=96, refs=(0, 6)):
    """The toy world of r4d's estimator tests (box height = k / distance, k hidden per frame), with noise images."""
    rng = np.random.default_rng(seed)
    frames = []
    for i in range(n):
        k = rng.uniform(500, 1500)

        def box_at(d):
            h = k / d * 0.1
            w = 1.6 * h
            cx, cy = rng.uniform(0.2, 0.8) * width, 40 + 200.0 / d
            return (cx - w / 2, cy - h / 2, cx + w / 2, cy + h / 2)
        targets = [(box_at(d), d) for d in rng.uniform(40, 120, 2)]
        references = [(box_at(d), d, "lidar", 1.0) for d in rng.uniform(8, 40, rng.integers(refs[0], refs[1] + 1))]
        image = rng.uniform(size=(height, width, 3)).astype(np.float32)
        frames.append(Frame(width, height, image, targets, references, f"toy{i}"))
    return frames


def kitti_frames(root, split, reference_range, size):
    """KITTI object format: label_2 objects nearer than reference_range become LiDAR references, the
    rest targets (the pseudo long-range cut); image_2/<id>.png resized to size = (W, H)."""
    from PIL import Image
    ids = open(os.path.join(root, "ImageSets", split + ".txt")).read().split()
    frames = []
    for fid in ids:
        path = os.path.join(root, "image_2", fid + ".png")
        if not os.path.exists(path):
            raise FileNotFoundError(f"{path}: the backbone needs the images (use --synthetic without them)")
        img = Image.open(path).convert("RGB")
        sx, sy = size[0] / img.width, size[1] / img.height
        image = np.asarray(img.resize(size), dtype=np.float32) / 255.0
        targets, references = [], []
        for line in open(os.path.join(root, "label_2", fid + ".txt")):
            v = line.split()
            if not v or v[0] in ("DontCare", "Misc"):
                continue
            box = (float(v[4]) * sx, float(v[5]) * sy, float(v[6]) * sx, float(v[7]) * sy)
            if box[2] - box[0] <= 0 or box[3] - box[1] <= 0:
                continue
            z = float(v[13])
            if z <= 0:
                continue
            (references if z < reference_range else targets).append(
                (box, z, "lidar", 1.0) if z < reference_range else (box, z))
        if targets:
            frames.append(Frame(size[0], size[1], image, targets, references, fid))
    return frames


def train(args):
    """Data-parallel training: torchrun starts the processes, gloo reduces the gradients on CPU."""
    import torch.distributed as dist
    from torch.nn.parallel import DistributedDataParallel as DDP
    distributed = "WORLD_SIZE" in os.environ
    if distributed:
        dist.init_process_group("gloo")
    rank, world = (dist.get_rank(), dist.get_world_size()) if distributed else (0, 1)
    torch.set_num_threads(args.threads)
    torch.manual_seed(args.seed)  # same initial weights on every rank (DDP also broadcasts rank 0's)
    cfg = preset(args.preset)
    if args.kitti:
        frames = kitti_frames(args.kitti, args.split, args.reference_range, (args.image_width, args.image_height))
    else:
        frames = synthetic_frames(args.synthetic, args.seed)
    mine = frames[rank::world]  # each rank its shard
    model = Estimator(cfg)
    # A batch whose targets have no references leaves the fusion unused: let DDP allow that.
    ddp = DDP(model, find_unused_parameters=True) if distributed else model
    opt = torch.optim.Adam(model.parameters(), lr=args.lr)
    model.train()
    for step in range(args.steps):
        batch = [mine[(step * args.batch + i) % len(mine)] for i in range(args.batch)]
        opt.zero_grad(set_to_none=False)  # keep the gradient buffers: no fresh allocations per step
        loss = loss_of(ddp, batch)
        loss.backward()
        opt.step()
        value = loss.detach().clone()
        if distributed:
            dist.all_reduce(value)
            value /= world
        if rank == 0:
            print(f"step {step} loss {value.item():.5f} (world {world})", flush=True)
    if rank == 0 and args.out:
        export_safetensors(model, args.out)
        print(f"wrote {args.out} ({cfg.signature()})")
    if distributed:
        dist.destroy_process_group()


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="cmd", required=True)
    t = sub.add_parser("train")
    t.add_argument("--preset", default="tiny-r4d")
    t.add_argument("--kitti", help="KITTI-format root (label_2, image_2, ImageSets)")
    t.add_argument("--split", default="train")
    t.add_argument("--reference-range", type=float, default=40.0)
    t.add_argument("--image-width", type=int, default=1248)
    t.add_argument("--image-height", type=int, default=384)
    t.add_argument("--synthetic", type=int, default=16, help="frames of the toy world (without --kitti)")
    t.add_argument("--steps", type=int, default=10)
    t.add_argument("--batch", type=int, default=2)
    t.add_argument("--lr", type=float, default=1e-3)
    t.add_argument("--threads", type=int, default=1)
    t.add_argument("--seed", type=int, default=1)
    t.add_argument("--out", help="export the trained weights here (.safetensors, for r4d)")
    s = sub.add_parser("signature")
    s.add_argument("--preset", default="paper-r4d")
    args = ap.parse_args(argv)
    if args.cmd == "train":
        train(args)
    else:
        print(preset(args.preset).signature())


if __name__ == "__main__":
    main()
