"""r4d from Python: the C++ estimator (the compiled module r4d._r4d) with numpy arrays.

    import r4d
    model = r4d.open("kitti-geometry")                        # a model file, or a bundled model's name
    frames = r4d.load_frames("data/kitti_sample", "sample", model)  # read as the model trained
    out = model.predict(frames)                               # per frame: "distance", "references", ...
                                                              # (batch=8: faster, equal to within float rounding)
    metrics = r4d.evaluate(model, frames)                     # the metrics schema (docs/data.md)
    model.draw(frames[0], "frame.png")                        # r4d predict --draw's picture
    r4d.train("data/kitti_sample", "sample", model="geometry", out="mine.safetensors")  # as `r4d train`

A frame from arrays (boxes are x1, y1, x2, y2 in pixels; distances in metres along the optical
axis; the camera KITTI's 3 x 4 P2 or a 3 x 3 matrix):

    f = r4d.Frame(camera=P2, width=1242, height=375,
                  target_boxes=np.array([[600, 170, 640, 200]]), target_classes=["Car"],
                  reference_boxes=np.array([[400, 160, 520, 240]]), reference_distances=[25.0],
                  reference_kinds=["lidar"], reference_classes=["Car"])

Optional: target_distances (ground truth, for evaluate), target_tracks, reference_confidences,
image (float H x W x 3 in [0, 1], for the image models). Bad input raises r4d.Error (a ValueError)
with the library's message, or a TypeError / ValueError naming the argument.

Predictor.predict(frames, batch=1) predicts `batch` frames at a time; 1 (the default) gives
`r4d predict`'s numbers bit for bit; larger batches are faster and agree to within float rounding
(the fusion weights' sums run in another order). It releases the GIL: threads sharing one
predictor predict at once.
"""
import json as _json
import os as _os

from ._r4d import Error, Frame, Predictor, __version__, source_models_dir as _source_models_dir
from . import _r4d

__all__ = ["Error", "Frame", "Predictor", "open", "load_frames", "evaluate", "train", "bundled_models", "__version__"]


def _model_folders():
    """Where bundled models are looked for after R4D_MODELS_DIR: the installed prefix's
    share/r4d/models (this package is <prefix>/lib/python3/dist-packages/r4d), then the build
    tree's source models/."""
    here = _os.path.dirname(_os.path.abspath(__file__))
    folders = [_os.path.normpath(_os.path.join(here, "..", "..", "..", "..", "share", "r4d", "models"))]
    if _source_models_dir:
        folders.append(_source_models_dir)
    return folders


def open(model, sample_check=True):
    """The model file `model` (a path, or a bundled model's name) as a Predictor of its composition.
    sample_check=False skips re-running the file's parity sample."""
    return _r4d.open_model(str(model), sample_check, _model_folders())


def bundled_models():
    """{name: path} of the bundled models found."""
    return {name: str(path) for name, path in _r4d.bundled_models(_model_folders())}


def load_frames(root, split, model, keep_frames_without_targets=False):
    """The frames of `split` of a KITTI object root (label_2/) or tracking root (label_02/), read
    for `model` as it was trained (its data options; a temporal model streams each drive)."""
    return model.load_frames(_os.fspath(root), split, keep_frames_without_targets)


def evaluate(model, frames, bins=None, charts=None):
    """`model` on `frames` (targets with ground truth): the metrics schema of `r4d evaluate --out`'s
    metrics.json as a dict (metrics, per-distance bins, intervals where the model has a spread).
    bins: the distance bins' edges (r4d evaluate's by default); charts: a folder for its
    scatter.svg|png and per_range.svg|png."""
    return _json.loads(model.evaluate_json(frames, list(bins) if bins is not None else [], 8,
                                           _os.fspath(charts) if charts is not None else None))


def train(root, split, model, out, epochs=None, sigma=None, seed=1, val_split=None, calibration_split=None,
          cutoff=40.0, radar=False, map=False, estimates=None, resume=False):
    """Trains the composition `model` ("geometry", "geometry-laplace", "geometry-temporal", ...; `r4d
    models` lists them) with its recipe on `split` of `root` and writes the model file `out`, as
    `r4d train` does (the same flags; progress on stderr; <out>.state while training). Returns
    the summary: {"model", "out", "train_seconds"} and with val_split "best_epoch" and "val"."""
    return _json.loads(_r4d.train_json(_os.fspath(root), split, model, _os.fspath(out), epochs, sigma, seed, val_split,
                                       calibration_split, cutoff, radar, map, estimates, resume))
