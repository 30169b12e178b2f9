#!/usr/bin/python3
"""Parity fixtures: the PyTorch mirror's weights, frames and predictions for r4d's parity test.

    /usr/bin/python3 tools/torch/make_parity_fixtures.py --out tests/fixtures/parity
    /usr/bin/python3 tools/torch/make_parity_fixtures.py --check tests/fixtures/parity
    /usr/bin/python3 tools/torch/make_parity_fixtures.py --check-r4d DIR   (files r4d_test_parity exported)

Writes, for the tiny compositions of r4d_mirror.py (ResNet-18 trunk, width 1/16, to layer2;
D = 16): R4D (Attention<2,16>), R4D-NA (Mean), target-only and R4D with LaplaceHead:
  <name>.safetensors   the mirror's weights under r4d's names, with r4d.signature metadata
                       (BatchNorm statistics and affine randomised so that they matter) and the
                       parity sample r4d's load checks
  frames.safetensors   the frames' images, U8 {H, W, 3} (the image is value / 255)
  parity.json          the frames' boxes and references (0, 1, 7 and 60 references, max_refs 50)
                       and each composition's predictions: distance (m), references, fusion
                       weights, relative distances (m), spreads (m)
--check regenerates into a temporary folder and compares with the given folder (weights bit for
bit, predictions to 1e-4 relative: the BLAS torch runs on, netlib or OpenBLAS, and the CPU move
them, by ~1e-6 on the machine that made them and by up to 1.24e-5 with OpenBLAS on an AMX Xeon):
the committed fixtures are what this script makes.
--check-r4d reads weights r4d saved (Estimator::save) and r4d's predictions with them, loads the
weights into the mirror and compares: the r4d -> PyTorch direction.
"""
import argparse
import json
import os
import sys
import tempfile

import numpy as np
import torch

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import r4d_mirror as m  # noqa: E402

MODELS = {"r4d": "tiny-r4d", "r4d_na": "tiny-r4d-na", "target_only": "tiny-target-only",
          "r4d_laplace": "tiny-r4d-laplace"}
WIDTH, HEIGHT = 160, 64
REFERENCE_COUNTS = (0, 1, 7, 60)
KIND_NAMES = ["lidar", "radar", "map", "other"]


def make_frames(seed=7):
    rng = np.random.default_rng(seed)
    frames = []

    def box():
        w, h = rng.uniform(6, 60), rng.uniform(5, 40)
        x, y = rng.uniform(0, WIDTH - w), rng.uniform(0, HEIGHT - h)
        return (float(x), float(y), float(x + w), float(y + h))
    for i, refs in enumerate(REFERENCE_COUNTS):
        image = rng.integers(0, 256, size=(HEIGHT, WIDTH, 3), dtype=np.uint8)
        targets = [(box(), float(rng.uniform(30, 120))) for _ in range(3)]
        references = [(box(), float(rng.uniform(5, 60)), KIND_NAMES[int(rng.integers(0, 4))],
                       float(rng.uniform(0.2, 1.0))) for _ in range(refs)]
        frames.append((image, m.Frame(WIDTH, HEIGHT, image.astype(np.float32) / np.float32(255), targets,
                                      references, f"parity{i}")))
    return frames


def make_model(preset, seed):
    torch.manual_seed(seed)
    model = m.Estimator(m.preset(preset))
    with torch.no_grad():
        for mod in model.modules():
            if isinstance(mod, torch.nn.BatchNorm2d):
                mod.running_mean.uniform_(-0.2, 0.2)
                mod.running_var.uniform_(0.5, 1.5)
                mod.weight.uniform_(0.5, 1.5)
                mod.bias.uniform_(-0.2, 0.2)
            if isinstance(mod, torch.nn.LayerNorm):
                mod.weight.uniform_(0.5, 1.5)
                mod.bias.uniform_(-0.2, 0.2)
        # Attention scores spread enough that the weights differ visibly from uniform.
        if isinstance(model.fusion, m.Attention):
            model.fusion.score.weight.mul_(8.0)
        # Distances of tens of metres rather than values under the 1 m clamp; spreads of metres and a
        # calibration that is not 1.
        first = model.heads["laplace" if "laplace" in model.heads else "absolute"]
        first.mlp.layers[-1].linear.bias.fill_(0.5)
        if "laplace" in model.heads:
            first.spread.layers[-1].linear.bias.fill_(-3.0)
            # A calibration unlike the identity on both sides: factors, powers, exponents, tail.
            first.calibration.copy_(torch.tensor([[1.25, 1.0, 0.3, 1.6, 0.5, 0.6, 0.8]]))
    return model.eval()


def frame_json(f):
    return {"id": f.id, "width": f.width, "height": f.height,
            "targets": [{"box": list(b), "distance": d} for b, d in f.targets],
            "references": [{"box": list(b), "distance": d, "kind": k, "confidence": c}
                           for b, d, k, c in f.references]}


def predictions(model, frames):
    return [model.predict([f])[0] for f in frames]


def generate(out):
    os.makedirs(out, exist_ok=True)
    torch.set_num_threads(1)
    frames = make_frames()
    write_u8_images(os.path.join(out, "frames.safetensors"), [img for img, _ in frames])
    doc = {"frames": [frame_json(f) for _, f in frames], "models": {}}
    for seed, (name, preset) in enumerate(MODELS.items()):
        model = make_model(preset, 100 + seed)
        m.export_safetensors(model, os.path.join(out, name + ".safetensors"))
        doc["models"][name] = {"signature": model.cfg.signature(),
                               "predictions": predictions(model, [f for _, f in frames])}
    with open(os.path.join(out, "parity.json"), "w") as fh:
        json.dump(doc, fh, indent=1)
        fh.write("\n")


def write_u8_images(path, images):
    """safetensors with U8 tensors (json + struct, as m.write_safetensors does for F32)."""
    import struct
    header, offset, blobs = {}, 0, []
    for i, img in enumerate(images):
        a = np.ascontiguousarray(img, dtype=np.uint8)
        header[f"image.{i}"] = {"dtype": "U8", "shape": list(a.shape), "data_offsets": [offset, offset + a.nbytes]}
        offset += a.nbytes
        blobs.append(a.tobytes())
    text = json.dumps(header, separators=(",", ":")).encode()
    text += b" " * ((8 - len(text) % 8) % 8)
    with open(path, "wb") as f:
        f.write(struct.pack("<Q", len(text)) + text + b"".join(blobs))


def close(a, b, rel, what, floor=1e-3):
    """Max of |a - b| / max(|b|, floor) must be <= rel."""
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    if a.shape != b.shape:
        raise SystemExit(f"{what}: shapes {a.shape} vs {b.shape}")
    err = np.max(np.abs(a - b) / np.maximum(np.abs(b), floor)) if a.size else 0.0
    if err > rel:
        raise SystemExit(f"{what}: max relative difference {err:.3g} > {rel}")
    return err


def compare_predictions(got, want, what, rel_distance, abs_weight):
    worst = [0.0, 0.0]
    for fi, (pg, pw) in enumerate(zip(got, want)):
        for ti, (a, b) in enumerate(zip(pg, pw)):
            where = f"{what} frame {fi} target {ti}"
            if a["references"] != b["references"]:
                raise SystemExit(f"{where}: references {a['references']} vs {b['references']}")
            worst[0] = max(worst[0], close([a["distance"]], [b["distance"]], rel_distance, where + " distance"))
            # d_target - d_ref passes through 0: relative to at least 1 m.
            close(a["relative"], b["relative"], rel_distance, where + " relative", floor=1.0)
            close([a.get("spread", 0.0)], [b.get("spread", 0.0)], rel_distance, where + " spread")
            dw = np.max(np.abs(np.subtract(a["weights"], b["weights"]))) if a["weights"] else 0.0
            if dw > abs_weight:
                raise SystemExit(f"{where}: fusion weights differ by {dw:.3g} > {abs_weight}")
            worst[1] = max(worst[1], dw)
    return worst


def check(committed):
    with tempfile.TemporaryDirectory() as tmp:
        generate(tmp)
        for name in list(MODELS) + ["frames"]:
            a, _ = m.read_safetensors(os.path.join(tmp, name + ".safetensors"))
            b, _ = m.read_safetensors(os.path.join(committed, name + ".safetensors"))
            if a.keys() != b.keys() or any(not np.array_equal(a[k], b[k]) for k in a):
                raise SystemExit(f"{name}.safetensors: regenerated tensors differ from the committed ones")
        new = json.load(open(os.path.join(tmp, "parity.json")))
        old = json.load(open(os.path.join(committed, "parity.json")))
        if new["frames"] != old["frames"]:
            raise SystemExit("parity.json: regenerated frames differ from the committed ones")
        for name in MODELS:
            compare_predictions(new["models"][name]["predictions"], old["models"][name]["predictions"], name,
                                1e-4, 1e-5)
    print("parity fixtures reproduced")


def check_r4d(exported, committed):
    """r4d -> PyTorch: weights r4d initialised and saved, r4d's predictions with them on the fixture frames."""
    doc = json.load(open(os.path.join(committed, "parity.json")))
    images, _ = m.read_safetensors(os.path.join(committed, "frames.safetensors"))
    frames = []
    for i, fj in enumerate(doc["frames"]):
        img = images[f"image.{i}"].astype(np.float32) / np.float32(255)
        frames.append(m.Frame(fj["width"], fj["height"], img, [(tuple(t["box"]), t["distance"]) for t in fj["targets"]],
                              [(tuple(r["box"]), r["distance"], r["kind"], r["confidence"]) for r in fj["references"]],
                              fj["id"]))
    torch.set_num_threads(1)
    for name, preset in MODELS.items():
        model = m.Estimator(m.preset(preset))
        m.load_safetensors(model, os.path.join(exported, name + ".safetensors"))
        want = json.load(open(os.path.join(exported, name + ".json")))
        d, w = compare_predictions(predictions(model.eval(), frames), want, name + " (r4d weights)", 1e-4, 1e-5)
        print(f"{name}: r4d-saved weights in the mirror: distance rel diff {d:.2g}, weight abs diff {w:.2g}")


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out")
    ap.add_argument("--check")
    ap.add_argument("--check-r4d", help="folder where r4d_test_parity exported (R4D_PARITY_EXPORT)")
    ap.add_argument("--fixtures", default=os.path.join(os.path.dirname(__file__), "..", "..", "tests", "fixtures",
                                                       "parity"))
    args = ap.parse_args()
    if args.out:
        generate(args.out)
    if args.check:
        check(args.check)
    if args.check_r4d:
        check_r4d(args.check_r4d, args.fixtures)


if __name__ == "__main__":
    main()
