#!/usr/bin/python3
"""Fixtures for r4d's ROIAlign and tensor-file readers (tests/cnn), made by the originals.

roi_align.safetensors: torchvision.ops.roi_align outputs and autograd input gradients on a fixed
random feature map (2 x 8 x 13 x 17, NCHW as torch stores it), for boxes inside, on the border,
partly and fully outside and of zero size, at several spatial scales, aligned True/False and
sampling_ratio -1/2 (plus a non-square output). The file is written here with json + struct +
numpy (no safetensors package), so the C++ reader is also tested against an independent writer.
The gradient is of L = sum(w * out) with w[i] = cos(0.37 * i) over torch's flat output index.

numpy_*.npy / numpy_*.npz: files written by numpy itself (v1 headers, C and Fortran order, <f4,
<f8, <i8, |b1, stored and deflated zip entries); values are arange-based so tests know them.

Usage: make_roi_fixtures.py [OUT_DIR]         (default: tests/fixtures/roi beside this repo)
       make_roi_fixtures.py --check [OUT_DIR] (regenerate in a temp dir, compare with OUT_DIR)
Run with Debian's /usr/bin/python3 (torch 1.13, torchvision 0.14).
"""
import json
import os
import struct
import sys
import tempfile

import numpy as np
import torch
import torchvision

FEATURE_SHAPE = (2, 8, 13, 17)  # N, C, H, W
# Boxes in feature-map pixels (batch, x1, y1, x2, y2); divided by the spatial scale per config.
FEATURE_BOXES = [
    (0, 2.3, 1.7, 9.8, 8.4),       # inside
    (1, 0.5, 0.5, 16.2, 12.1),     # inside, nearly the whole map
    (0, 4.1, 5.2, 5.0, 5.9),       # smaller than a bin
    (1, 0.0, 0.0, 17.0, 13.0),     # exactly the map
    (0, -0.5, 10.0, 6.0, 13.5),    # over the bottom border
    (0, 12.0, 9.0, 22.0, 18.0),    # partly outside (bottom right)
    (1, -5.0, -4.0, 3.0, 2.0),     # partly outside (top left)
    (0, -1.2, -0.9, 0.3, 0.6),     # around the -1 drop limit
    (0, 20.0, 15.0, 30.0, 25.0),   # fully outside
    (1, -10.0, -10.0, -3.0, -2.0), # fully outside, negative
    (0, 5.0, 5.0, 5.0, 5.0),       # zero size
    (1, 3.0, 2.0, 3.0, 9.0),       # zero width
    (1, 7.7, 3.3, 15.1, 11.9),     # inside, image 1
]
# (spatial_scale, aligned, sampling_ratio, (output_h, output_w))
CONFIGS = [(scale, aligned, sr, (7, 7)) for scale in (1.0, 0.0625) for aligned in (False, True) for sr in (-1, 2)]
CONFIGS.append((0.5, True, 3, (3, 5)))


def write_safetensors(path, tensors, metadata):
    """The safetensors format: u64 LE header size, JSON header padded with spaces to 8 bytes, data."""
    header, blobs, offset = {}, [], 0
    for name in sorted(tensors):
        a = np.ascontiguousarray(tensors[name])
        dtype = {np.dtype("float32"): "F32", np.dtype("float64"): "F64", np.dtype("int64"): "I64",
                 np.dtype("float16"): "F16"}[a.dtype]
        raw = a.astype(a.dtype.newbyteorder("<")).tobytes()
        header[name] = {"dtype": dtype, "shape": list(a.shape), "data_offsets": [offset, offset + len(raw)]}
        blobs.append(raw)
        offset += len(raw)
    if metadata:
        header["__metadata__"] = metadata
    text = json.dumps(header, separators=(",", ":"), sort_keys=True).encode()
    text += b" " * ((8 - len(text) % 8) % 8)
    with open(path, "wb") as f:
        f.write(struct.pack("<Q", len(text)))
        f.write(text)
        for raw in blobs:
            f.write(raw)


def make_roi(out_dir):
    torch.manual_seed(1234)
    x = torch.randn(FEATURE_SHAPE, dtype=torch.float32)
    tensors = {"input": x.numpy()}
    configs = []
    for i, (scale, aligned, sr, size) in enumerate(CONFIGS):
        boxes = torch.tensor([[b, x1 / scale, y1 / scale, x2 / scale, y2 / scale]
                              for b, x1, y1, x2, y2 in FEATURE_BOXES], dtype=torch.float32)
        xi = x.clone().requires_grad_(True)
        out = torchvision.ops.roi_align(xi, boxes, output_size=size, spatial_scale=scale,
                                        sampling_ratio=sr, aligned=aligned)
        w = torch.cos(0.37 * torch.arange(out.numel(), dtype=torch.float64)).float().reshape(out.shape)
        (out * w).sum().backward()
        tensors[f"boxes.{i}"] = boxes.numpy()
        tensors[f"output.{i}"] = out.detach().numpy()
        tensors[f"grad.{i}"] = xi.grad.numpy()
        configs.append({"spatial_scale": scale, "aligned": aligned, "sampling_ratio": sr,
                        "output_height": size[0], "output_width": size[1]})
    metadata = {"configs": json.dumps(configs), "torch": torch.__version__,
                "torchvision": torchvision.__version__, "layout": "input NCHW, output [K, C, PH, PW]"}
    write_safetensors(os.path.join(out_dir, "roi_align.safetensors"), tensors, metadata)


def make_numpy(out_dir):
    a = np.arange(12, dtype=np.float32).reshape(3, 4) * 0.5 - 1.0
    np.save(os.path.join(out_dir, "numpy_f4_c.npy"), a)
    b = np.asfortranarray(np.arange(24, dtype=np.float64).reshape(2, 3, 4) / 8.0)
    np.save(os.path.join(out_dir, "numpy_f8_fortran.npy"), b)
    np.save(os.path.join(out_dir, "numpy_i8.npy"), np.arange(-3, 3, dtype=np.int64))
    np.save(os.path.join(out_dir, "numpy_bool.npy"), np.array([True, False, True]))
    np.save(os.path.join(out_dir, "numpy_scalar.npy"), np.float32(2.5))
    np.savez(os.path.join(out_dir, "numpy_stored.npz"), weight=a, bias=np.arange(4, dtype=np.float32),
             count=np.array(7, dtype=np.int64))
    np.savez_compressed(os.path.join(out_dir, "numpy_deflated.npz"), weight=a, fortran=b)


def main(argv):
    check = "--check" in argv
    args = [a for a in argv if a != "--check"]
    here = os.path.dirname(os.path.abspath(__file__))
    out_dir = args[0] if args else os.path.join(here, "..", "..", "tests", "fixtures", "roi")
    if not check:
        os.makedirs(out_dir, exist_ok=True)
        make_roi(out_dir)
        make_numpy(out_dir)
        return 0
    # Zip entries carry timestamps, so .npz files are compared by content, the rest byte for byte.
    with tempfile.TemporaryDirectory() as tmp:
        make_roi(tmp)
        make_numpy(tmp)
        bad = []
        for name in sorted(os.listdir(tmp)):
            new, old = os.path.join(tmp, name), os.path.join(out_dir, name)
            if not os.path.exists(old):
                bad.append(f"{name}: missing in {out_dir}")
            elif name.endswith(".npz"):
                with np.load(new) as n, np.load(old) as o:
                    if sorted(n.files) != sorted(o.files) or any(not np.array_equal(n[k], o[k]) for k in n.files):
                        bad.append(f"{name}: contents differ")
            elif open(new, "rb").read() != open(old, "rb").read():
                bad.append(f"{name}: bytes differ")
        for b in bad:
            print("fixture not reproduced:", b)
        print("all fixtures reproduced" if not bad else f"{len(bad)} fixtures differ")
        return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
