#!/usr/bin/env python3
"""Reference outputs of the official MediaPipe BlazePose runtime for SAMe's camera tests.

Run ONCE, by hand, when the test images or the pinned models change; the outputs are
committed under `edge/tests/data/camera/` and compared by `edge/tests/camera_blazepose.rs`.
No test or agent runs Python.

    python3 -m venv /tmp/mpvenv
    /tmp/mpvenv/bin/pip install mediapipe==0.10.21 tflite-runtime==2.14.0 \
        scikit-image matplotlib pillow
    /tmp/mpvenv/bin/python tools/blazepose_reference.py --prepare   # writes the test PNGs
    /tmp/mpvenv/bin/python tools/blazepose_reference.py             # writes reference.json

`--prepare` writes the two public-domain photographs as PNG (downscaled to keep the test data
small): scikit-image's `astronaut.png` (NASA, public domain) and matplotlib's
`grace_hopper.jpg` (public domain). The synthetic render (`synthetic_supine.png`) is written by
the ignored Rust test `write_synthetic_test_image` in `edge/tests/camera_blazepose.rs`.

Note: `mediapipe.solutions.pose` in 0.10.21 runs the landmark heatmap refinement with the
calculator's default 9 x 9 kernel, not the 7 x 7 of the graph file: `solutions/pose.py` never
imports `refine_landmarks_from_heatmap_calculator_pb2`, so that option is dropped on the way to
C++. SAMe matches this runtime (`HEATMAP_KERNEL` in `edge/src/camera/blazepose/landmarks.rs`;
evidence in `edge/tests/data/camera/README.md`).

Two things are recorded per the brief "compare the same stages":

1. The pipeline, through the official graph (`mediapipe.solutions.pose`, static image mode,
   model complexity 1 = `pose_landmark_full.tflite`, segmentation on), asking the graph for its
   intermediate streams too: the detection (`pose_detection`: relative box, 4 keypoints,
   score), the ROI from it (`pose_rect_from_detection`), the 33 normalized landmarks (x, y, z,
   visibility, presence), the 33 world landmarks and the segmentation mask (fraction > 0.5
   and a 32 x 32 block-mean grid).
2. The bare models, through the TFLite interpreter (`tflite_runtime`, XNNPACK), on inputs that
   the Rust side can rebuild exactly: the image resized by nearest neighbour (source index
   `floor(i * size / n)`) to 224 x 224 (values `2 p / 255 - 1`) and 256 x 256 (values
   `p / 255`). Recorded: the 16 best anchors' raw regressors and logits, per-output sums, and
   every landmark-model output except the heatmap and mask (summarised).
"""

import argparse
import json
import os
import pathlib

import numpy as np
from PIL import Image

ROOT = pathlib.Path(__file__).resolve().parent.parent
DATA = ROOT / "edge" / "tests" / "data" / "camera"
MODELS = pathlib.Path(
    os.environ.get("SAME_MODELS_DIR", pathlib.Path.home() / ".cache" / "same" / "models")
) / "blazepose"
IMAGES = ["astronaut.png", "grace_hopper.png", "synthetic_supine.png"]


def prepare():
    import matplotlib.cbook
    import skimage.data

    DATA.mkdir(parents=True, exist_ok=True)
    astronaut = Image.fromarray(skimage.data.astronaut())
    astronaut.resize((320, 320), Image.LANCZOS).save(DATA / "astronaut.png", optimize=True)
    with matplotlib.cbook.get_sample_data("grace_hopper.jpg") as f:
        hopper = Image.open(f).convert("RGB")
        w, h = hopper.size
        hopper.resize((280, round(280 * h / w)), Image.LANCZOS).save(
            DATA / "grace_hopper.png", optimize=True
        )


def nearest(img, n):
    h, w = img.shape[:2]
    rows = (np.arange(n) * h) // n
    cols = (np.arange(n) * w) // n
    return img[rows][:, cols]


def bare_models(img):
    import tflite_runtime.interpreter as tfl

    out = {}
    det = tfl.Interpreter(model_path=str(MODELS / "pose_detection.tflite"))
    det.allocate_tensors()
    x = nearest(img, 224).astype(np.float32) * (2.0 / 255.0) - 1.0
    det.set_tensor(det.get_input_details()[0]["index"], x[None])
    det.invoke()
    outs = {d["name"]: det.get_tensor(d["index"]) for d in det.get_output_details()}
    boxes, scores = outs["Identity"][0], outs["Identity_1"][0, :, 0]
    best = np.argsort(-scores, kind="stable")[:16]
    out["detector"] = {
        "best_anchors": [int(i) for i in best],
        "logits": [float(scores[i]) for i in best],
        "regressors": [[float(v) for v in boxes[i]] for i in best],
        "regressor_sum": float(np.sum(boxes, dtype=np.float64)),
        "regressor_abs_sum": float(np.sum(np.abs(boxes), dtype=np.float64)),
        "logit_sum": float(np.sum(scores, dtype=np.float64)),
    }
    lm = tfl.Interpreter(model_path=str(MODELS / "pose_landmark_full.tflite"))
    lm.allocate_tensors()
    x = nearest(img, 256).astype(np.float32) / 255.0
    lm.set_tensor(lm.get_input_details()[0]["index"], x[None])
    lm.invoke()
    outs = {d["name"]: lm.get_tensor(d["index"]) for d in lm.get_output_details()}
    seg, heat = outs["Identity_2"], outs["Identity_3"]
    out["landmark"] = {
        "landmarks": [float(v) for v in outs["Identity"][0]],
        "pose_flag": float(outs["Identity_1"][0, 0]),
        "world": [float(v) for v in outs["Identity_4"][0]],
        "segmentation_sum": float(np.sum(seg, dtype=np.float64)),
        "segmentation_abs_sum": float(np.sum(np.abs(seg), dtype=np.float64)),
        "heatmap_sum": float(np.sum(heat, dtype=np.float64)),
        "heatmap_abs_sum": float(np.sum(np.abs(heat), dtype=np.float64)),
    }
    return out


def pipeline(img):
    from mediapipe.python.solution_base import SolutionBase

    graph = SolutionBase(
        binary_graph_path="mediapipe/modules/pose_landmark/pose_landmark_cpu.binarypb",
        side_inputs={
            "model_complexity": 1,
            "smooth_landmarks": False,
            "enable_segmentation": True,
            "smooth_segmentation": False,
            "use_prev_landmarks": False,
        },
        outputs=[
            "pose_detection",
            "pose_rect_from_detection",
            "pose_landmarks",
            "pose_world_landmarks",
            "segmentation_mask",
        ],
    )
    r = graph.process(input_data={"image": img})
    graph.close()
    if r.pose_landmarks is None:
        return {"person": False}
    ld = r.pose_detection.location_data
    box = ld.relative_bounding_box
    rect = r.pose_rect_from_detection
    mask = np.asarray(r.segmentation_mask, dtype=np.float64)
    h, w = mask.shape
    grid = [
        [
            float(mask[(i * h) // 32 : ((i + 1) * h) // 32, (j * w) // 32 : ((j + 1) * w) // 32].mean())
            for j in range(32)
        ]
        for i in range(32)
    ]
    return {
        "person": True,
        "detection": {
            "score": float(r.pose_detection.score[0]),
            "box": [box.xmin, box.ymin, box.width, box.height],
            "keypoints": [[k.x, k.y] for k in ld.relative_keypoints],
        },
        "roi": {
            "x_center": rect.x_center,
            "y_center": rect.y_center,
            "width": rect.width,
            "height": rect.height,
            "rotation": rect.rotation,
        },
        "landmarks": [
            [l.x, l.y, l.z, l.visibility, l.presence] for l in r.pose_landmarks.landmark
        ],
        "world_landmarks": [[l.x, l.y, l.z] for l in r.pose_world_landmarks.landmark],
        "mask_fraction": float((mask > 0.5).mean()),
        "mask_grid_32": grid,
    }


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--prepare", action="store_true", help="write the photographs as PNG")
    args = ap.parse_args()
    if args.prepare:
        prepare()
        return
    import mediapipe
    import tflite_runtime

    ref = {
        "generator": "tools/blazepose_reference.py",
        "mediapipe": mediapipe.__version__,
        "tflite_runtime": tflite_runtime.__version__,
        "models": json.loads((MODELS / "manifest.json").read_text())["files"],
        "images": {},
    }
    for name in IMAGES:
        path = DATA / name
        if not path.exists():
            print(f"skipping {name}: not written yet")
            continue
        img = np.asarray(Image.open(path).convert("RGB"))
        entry = {"width": img.shape[1], "height": img.shape[0]}
        entry["pipeline"] = pipeline(img)
        entry["bare_models"] = bare_models(img)
        ref["images"][name] = entry
        print(name, "person" if entry["pipeline"]["person"] else "no person")
    (DATA / "reference.json").write_text(json.dumps(ref, indent=1) + "\n")


if __name__ == "__main__":
    main()
