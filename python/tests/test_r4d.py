"""The Python module against the `r4d` command and the C++ library's checks: the same numbers bit
for bit, frames from numpy, threads, the metrics schema, and bad input as clear exceptions.
Run by CTest (python_bindings) with PYTHONPATH at the build tree's python/, R4D_CLI the `r4d`
command, R4D_SOURCE_DIR the source tree and R4D_TEST_WORK a scratch folder."""
import json
import os
import shutil
import subprocess
import threading

import numpy as np
import pytest

import r4d

SOURCE = os.environ.get("R4D_SOURCE_DIR", os.path.join(os.path.dirname(__file__), "..", ".."))
SAMPLE = os.path.join(SOURCE, "data", "kitti_sample")
CLI = os.environ.get("R4D_CLI", "r4d")
SIM = os.environ.get("R4D_SIM", "r4d-sim")
WORK = os.environ.get("R4D_TEST_WORK", "/tmp/r4d_python_test")


@pytest.fixture(scope="module")
def work():
    shutil.rmtree(WORK, ignore_errors=True)
    os.makedirs(WORK)
    return WORK


@pytest.fixture(scope="module")
def model():
    return r4d.open("kitti-geometry")


@pytest.fixture(scope="module")
def frames(model):
    return r4d.load_frames(SAMPLE, "sample", model, keep_frames_without_targets=True)


def test_open_bundled_model(model):
    assert model.name == "geometry"
    assert not model.has_spread and not model.needs_images and not model.temporal
    assert "kitti-geometry" in r4d.bundled_models()
    assert json.loads(model.metadata["r4d.data"])["cutoff"] == 40
    assert r4d.__version__.count(".") == 2


def test_predictions_equal_the_command_bit_for_bit(work, model, frames):
    out = os.path.join(work, "pred")
    subprocess.run([CLI, "predict", "--model", "kitti-geometry", "--root", SAMPLE, "--split", "sample", "--out", out],
                   check=True, capture_output=True)
    predictions = model.predict(frames)  # one frame at a time, as the command predicts
    batched = model.predict(frames, batch=8)
    assert len(predictions) == len(frames) > 5
    compared, compared_frames = 0, []
    for f, p in zip(frames, predictions):
        expected = json.load(open(os.path.join(out, f.id + ".json")))["targets"]
        assert len(expected) == len(p["distance"]) == f.targets
        # Batched, the same to within float rounding of the fusion weights.
        assert np.allclose(batched[len(compared_frames)]["distance"], p["distance"], rtol=1e-6)
        compared_frames.append(f.id)
        for t, e in enumerate(expected):
            assert p["distance"][t] == e["distance"]  # the same double: JSON keeps all its digits
            assert list(p["references"][t]) == [r["index"] for r in e["references"]]
            assert list(p["weights"][t]) == [r["weight"] for r in e["references"]]
            compared += 1
    assert compared > 10


def test_a_frame_from_numpy_predicts_as_the_loaded_one(model, frames):
    for f in frames:
        if f.targets == 0:
            continue
        d = f.as_dict()
        again = r4d.Frame(id=d["id"], camera=d["camera"], width=d["width"], height=d["height"],
                          target_boxes=d["target_boxes"], target_classes=d["target_classes"],
                          reference_boxes=d["reference_boxes"], reference_distances=d["reference_distances"],
                          reference_kinds=d["reference_kinds"], reference_classes=d["reference_classes"],
                          reference_confidences=d["reference_confidences"])
        assert again.targets == f.targets and again.references == f.references
        a, b = model.predict(f), model.predict(again)
        assert np.array_equal(a["distance"], b["distance"])
        # A list of lists and float32 boxes are arrays of numbers too.
        listed = r4d.Frame(camera=d["camera"].tolist(), width=d["width"], height=d["height"],
                           target_boxes=d["target_boxes"].astype(np.float32), target_classes=d["target_classes"])
        assert model.predict(listed)["distance"].shape == (f.targets,)


def test_draw_writes_the_command_picture(work, model, frames):
    f = next(f for f in frames if f.targets >= 2)
    path = os.path.join(work, "drawn", f.id + ".png")
    model.draw(f, path)
    head = open(path, "rb").read(24)
    assert head[:8] == b"\x89PNG\r\n\x1a\n"
    with pytest.raises(r4d.Error, match="no target to draw"):
        model.draw(next(f for f in frames if f.targets == 0), path)


def test_threads_share_one_predictor(model, frames):
    expected = [p["distance"] for p in model.predict(frames)]
    results, errors = {}, []

    def run(k):
        try:
            results[k] = [p["distance"] for p in model.predict(frames)]
        except Exception as e:  # noqa: BLE001 - reported below
            errors.append(e)

    threads = [threading.Thread(target=run, args=(k,)) for k in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors
    for k in range(4):
        assert all(np.array_equal(a, b) for a, b in zip(results[k], expected))


def test_evaluate_gives_the_command_metrics_schema(work, model):
    out = os.path.join(work, "eval")
    subprocess.run([CLI, "evaluate", "--model", "kitti-geometry", "--root", SAMPLE, "--split", "sample", "--out", out],
                   check=True, capture_output=True)
    expected = json.load(open(os.path.join(out, "metrics.json")))
    got = r4d.evaluate(model, r4d.load_frames(SAMPLE, "sample", model), charts=os.path.join(work, "charts"))
    for chart in ("scatter.svg", "scatter.png", "per_range.svg", "per_range.png"):
        assert os.path.getsize(os.path.join(work, "charts", chart)) > 0, chart
    for key in ("count", "lt5", "lt10", "lt15", "abs_rel", "sq_rel", "rmse", "rmse_log", "by_distance"):
        assert got[key] == expected[key], key
    assert set(got) | {"model", "model_file"} == set(expected)


def test_a_model_trained_by_the_command_opens(work):
    path = os.path.join(work, "tiny.safetensors")
    subprocess.run([CLI, "train", "--root", SAMPLE, "--split", "sample", "--model", "geometry-laplace", "--epochs", "2",
                    "--out", path], check=True, capture_output=True)
    m = r4d.open(path)
    assert m.name == "geometry-laplace" and m.has_spread
    p = m.predict(r4d.load_frames(SAMPLE, "sample", m))
    first = next(x for x in p if len(x["distance"]) > 0)
    n = len(first["distance"])
    assert first["interval90"].shape == (n, 2) and first["interval80"].shape == (n, 2)
    assert np.all(first["interval90"][:, 0] <= first["distance"]) and np.all(first["distance"] <= first["interval90"][:, 1])
    assert np.all(first["interval90"][:, 1] - first["interval90"][:, 0] >= first["interval80"][:, 1] - first["interval80"][:, 0])


def test_a_temporal_model_streams_a_tracking_root_as_the_command_does(work):
    root, path = os.path.join(work, "drives"), os.path.join(work, "temporal.safetensors")
    subprocess.run([SIM, "--out", root, "--sequences", "4", "--length", "6", "--seed", "3", "--lighting", "day",
                    "--size", "320x96"], check=True, capture_output=True)
    subprocess.run([CLI, "train", "--root", root, "--split", "train", "--model", "geometry-temporal", "--epochs", "2",
                    "--out", path], check=True, capture_output=True)
    out = os.path.join(work, "temporal_eval")
    subprocess.run([CLI, "evaluate", "--model", path, "--root", root, "--split", "val", "--out", out],
                   check=True, capture_output=True)
    m = r4d.open(path)
    assert m.temporal
    frames = r4d.load_frames(root, "val", m)  # each drive streamed, with the model's own estimates
    kinds = set()
    for f in frames:
        kinds |= set(f.as_dict()["reference_kinds"])
    assert {"lidar", "past", "estimate"} <= kinds, kinds
    expected = json.load(open(os.path.join(out, "metrics.json")))
    got = r4d.evaluate(m, frames)
    assert got["abs_rel"] == expected["abs_rel"] and got["count"] == expected["count"] > 0


def test_a_model_trained_from_python_opens_in_the_command(work):
    path = os.path.join(work, "from_python.safetensors")
    summary = r4d.train(SAMPLE, "sample", model="geometry", out=path, epochs=2, seed=3)
    assert summary["model"] == "geometry" and summary["out"] == path and not os.path.exists(path + ".state")
    m = r4d.open(path)
    assert json.loads(m.metadata["r4d.trained_on"])["seed"] == 3
    out = os.path.join(work, "from_python_eval")
    subprocess.run([CLI, "evaluate", "--model", path, "--root", SAMPLE, "--split", "sample", "--out", out],
                   check=True, capture_output=True)
    assert json.load(open(os.path.join(out, "metrics.json")))["abs_rel"] == \
        r4d.evaluate(m, r4d.load_frames(SAMPLE, "sample", m))["abs_rel"]
    with pytest.raises(r4d.Error, match="unknown model 'nope'"):
        r4d.train(SAMPLE, "sample", model="nope", out=path)
    with pytest.raises(r4d.Error, match="reads a tracking root"):
        r4d.train(SAMPLE, "sample", model="geometry-temporal", out=path)


P2 = np.array([[721.5, 0, 609.6, 44.9], [0, 721.5, 172.9, 0.2], [0, 0, 1, 0.003]])


def frame(**changes):
    args = dict(camera=P2, width=1242, height=375, target_boxes=np.array([[600.0, 170, 640, 200]]),
                target_classes=["Car"], reference_boxes=np.array([[400.0, 160, 520, 240]]),
                reference_distances=[25.0], reference_kinds=["lidar"], reference_classes=["Car"])
    args.update(changes)
    return r4d.Frame(**args)


def test_bad_input_is_a_clear_exception(model):
    assert model.predict(frame())["distance"][0] > 0
    with pytest.raises(TypeError, match="target_boxes: expected an array of numbers"):
        frame(target_boxes=np.array([["a", "b", "c", "d"]]))
    with pytest.raises(ValueError, match=r"target_boxes: expected shape \(n, 4\)"):
        frame(target_boxes=np.zeros((1, 3)))
    with pytest.raises(r4d.Error, match="box corners must be finite"):
        frame(target_boxes=np.array([[600.0, np.nan, 640, 200]]))
    with pytest.raises(r4d.Error, match="reference distance must be finite and positive"):
        frame(reference_distances=[np.nan])
    with pytest.raises(r4d.Error, match="inverted box"):
        frame(reference_boxes=np.array([[520.0, 160, 400, 240]]))
    with pytest.raises(ValueError, match="reference_distances: expected 1 entries, got 2"):
        frame(reference_distances=[25.0, 30.0])
    with pytest.raises(ValueError, match="camera: expected a 3 x 4"):
        frame(camera=np.eye(2))
    with pytest.raises(r4d.Error, match="focal lengths must be positive"):
        frame(camera=np.zeros((3, 4)))
    with pytest.raises(r4d.Error, match="target_distances"):
        frame(target_distances=[-3.0])
    with pytest.raises(TypeError, match="image: expected a float array"):
        frame(image=np.zeros((375, 1242, 3), dtype=np.uint8))
    with pytest.raises(r4d.Error, match="image is 4 x 3 but the frame says 1242 x 375"):
        frame(image=np.zeros((3, 4, 3), dtype=np.float32))
    with pytest.raises(TypeError, match="frames: expected"):
        model.predict([frame(), "not a frame"])
    with pytest.raises(r4d.Error, match="not found"):
        r4d.open("no-such-model")
    with pytest.raises(r4d.Error):
        r4d.load_frames(os.path.join(SOURCE, "no-such-root"), "sample", model)
    assert issubclass(r4d.Error, ValueError)
