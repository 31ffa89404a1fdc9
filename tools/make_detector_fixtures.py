#!/usr/bin/env python3
"""Tiny ONNX models for the `network` detector's tests (detection/tests/network_*.rs, nodes/tests/network_node.rs).

Needs only `onnx` and `numpy` (`pip install onnx numpy`). Writes, under detection/tests/fixtures/:

- `detector_dense.onnx`: the `dense` layout as a fixed function of the input. `logits` is a 1x1
  convolution: background 0.5, left = 2R - G - B, right = 2G - R - B, so a pure red blob on a grey
  background is a left hand and a green one a right hand; `correspondence` is the image itself
  (identity 1x1 convolution). Symbolic height and width: any `input_size` works.
- `detector_yolact.onnx`: the `yolact` layout with constant outputs (initializers) plus a dummy
  dependence on the input (0 x mean(image)); `detector_yolact_expected.json` holds the decoding an
  independent numpy reference (below) makes of them at score 0.5, NMS IoU 0.5, at most 2 hands.
- `detector_bad_logits.onnx`: the dense layout with 2 logit channels instead of 3 (must be refused).
- `detector_fixed_64x48.onnx`: the dense model with its input fixed to [1, 3, 48, 64] (refused at any
  other `input_size`).
- `detector_log_corr.onnx`: the dense model with `correspondence` = log(image): -inf wherever a
  channel is 0, so a frame with one black pixel makes the model's output non-finite.
- `detector_dangling_output.onnx`: a graph output (`correspondence`) that no node produces; not a
  valid ONNX file (onnx.checker is skipped), on which tract's parser panics: the loader must
  report it as a bad model.
- `detector_rgbd.onnx`: the dense layout under the RGB-D contract (inputs `depth` then `image`, the
  order reversed on purpose): `logits` from the depth plane only — background 0, left = -4 x depth,
  right -100 — so every pixel nearer than the input's median depth is a left hand;
  `correspondence` is the image.

Run from the repository root: `python3 tools/make_detector_fixtures.py`. Deterministic (seed 7).
"""
import json
import os

import numpy as np
import onnx
from onnx import TensorProto, helper, numpy_helper

OUT = os.path.join(os.path.dirname(__file__), "..", "detection", "tests", "fixtures")
OPSET = [helper.make_opsetid("", 13)]


def image_input(h="H", w="W"):
    return helper.make_tensor_value_info("image", TensorProto.FLOAT, [1, 3, h, w])


def save(graph, name):
    model = helper.make_model(graph, opset_imports=OPSET, producer_name="make_detector_fixtures")
    model.ir_version = 8
    onnx.checker.check_model(model)
    onnx.save(model, os.path.join(OUT, name))


def conv1x1(name, inp, out, weight, bias):
    w = numpy_helper.from_array(weight.astype(np.float32).reshape(weight.shape[0], weight.shape[1], 1, 1), name + "_w")
    b = numpy_helper.from_array(bias.astype(np.float32), name + "_b")
    node = helper.make_node("Conv", [inp, name + "_w", name + "_b"], [out], kernel_shape=[1, 1])
    return node, [w, b]


def dense(name, classes, h="H", w="W"):
    rows = [[0.0, 0.0, 0.0], [2.0, -1.0, -1.0], [-1.0, 2.0, -1.0]][:classes]
    bias = [0.5, 0.0, 0.0][:classes]
    n1, i1 = conv1x1("logits", "image", "logits", np.array(rows), np.array(bias))
    n2, i2 = conv1x1("corr", "image", "correspondence", np.eye(3), np.zeros(3))
    graph = helper.make_graph(
        [n1, n2],
        "dense",
        [image_input(h, w)],
        [
            helper.make_tensor_value_info("logits", TensorProto.FLOAT, [1, classes, h, w]),
            helper.make_tensor_value_info("correspondence", TensorProto.FLOAT, [1, 3, h, w]),
        ],
        initializer=i1 + i2,
    )
    save(graph, name)


def log_corr():
    n1, i1 = conv1x1("logits", "image", "logits", np.array([[0.0, 0.0, 0.0], [2.0, -1.0, -1.0], [-1.0, 2.0, -1.0]]), np.array([0.5, 0.0, 0.0]))
    n2 = helper.make_node("Log", ["image"], ["correspondence"])
    graph = helper.make_graph(
        [n1, n2],
        "dense_log_corr",
        [image_input()],
        [
            helper.make_tensor_value_info("logits", TensorProto.FLOAT, [1, 3, "H", "W"]),
            helper.make_tensor_value_info("correspondence", TensorProto.FLOAT, [1, 3, "H", "W"]),
        ],
        initializer=i1,
    )
    save(graph, "detector_log_corr.onnx")


def dangling_output():
    n1, i1 = conv1x1("logits", "image", "logits", np.zeros((3, 3)), np.zeros(3))
    graph = helper.make_graph(
        [n1],
        "dangling_output",
        [image_input()],
        [
            helper.make_tensor_value_info("logits", TensorProto.FLOAT, [1, 3, "H", "W"]),
            helper.make_tensor_value_info("correspondence", TensorProto.FLOAT, [1, 3, "H", "W"]),
        ],
        initializer=i1,
    )
    model = helper.make_model(graph, opset_imports=OPSET, producer_name="make_detector_fixtures")
    model.ir_version = 8
    onnx.save(model, os.path.join(OUT, "detector_dangling_output.onnx"))


def rgbd():
    both = helper.make_node("Concat", ["image", "depth"], ["rgbd"], axis=1)
    n1, i1 = conv1x1("logits", "rgbd", "logits",
                     np.array([[0, 0, 0, 0.0], [0, 0, 0, -4.0], [0, 0, 0, 0.0]]), np.array([0, 0, -100.0]))
    n2, i2 = conv1x1("corr", "image", "correspondence", np.eye(3), np.zeros(3))
    graph = helper.make_graph(
        [both, n1, n2],
        "rgbd",
        [helper.make_tensor_value_info("depth", TensorProto.FLOAT, [1, 1, "H", "W"]), image_input()],
        [
            helper.make_tensor_value_info("logits", TensorProto.FLOAT, [1, 3, "H", "W"]),
            helper.make_tensor_value_info("correspondence", TensorProto.FLOAT, [1, 3, "H", "W"]),
        ],
        initializer=i1 + i2,
    )
    save(graph, "detector_rgbd.onnx")


# ---------------------------------------------------------------------------------------------
# yolact layout: constants and an independent numpy decoding
P, K, HP, WP = 6, 4, 8, 8


def yolact_tensors():
    rng = np.random.default_rng(7)
    priors = np.array(
        [
            [0.30, 0.30, 0.30, 0.30],  # left, high score
            [0.32, 0.31, 0.30, 0.30],  # left, overlaps prior 0: suppressed by NMS
            [0.70, 0.60, 0.30, 0.40],  # right
            [0.50, 0.80, 0.20, 0.20],  # low score: dropped
            [0.80, 0.20, 0.20, 0.20],  # left, lower score: cut by max_hands
            [0.50, 0.50, 0.90, 0.90],  # background
        ],
        dtype=np.float32,
    )
    loc = rng.normal(0.0, 0.5, (P, 4)).astype(np.float32)
    conf = np.array(
        [
            [0.0, 4.0, 0.5],
            [0.0, 3.5, 0.2],
            [0.0, 0.3, 3.8],
            [0.0, 0.4, 0.3],
            [0.0, 2.0, 0.1],
            [5.0, 0.1, 0.1],
        ],
        dtype=np.float32,
    )
    coeff = rng.normal(0.0, 1.0, (P, K)).astype(np.float32)
    proto = rng.normal(0.0, 1.0, (HP, WP, K)).astype(np.float32)
    corr = rng.uniform(0.0, 1.0, (3, 16, 16)).astype(np.float32)
    return priors, loc, conf, coeff, proto, corr


def reference_decode(priors, loc, conf, coeff, proto, score_threshold=0.5, nms_iou=0.5, max_hands=2):
    """Yolact/SSD decoding, written independently of the Rust code."""
    cxcy = priors[:, :2] + loc[:, :2] * 0.1 * priors[:, 2:]
    wh = priors[:, 2:] * np.exp(loc[:, 2:] * 0.2)
    boxes = np.clip(np.concatenate([cxcy - wh / 2, cxcy + wh / 2], axis=1), 0.0, 1.0)
    e = np.exp(conf - conf.max(axis=1, keepdims=True))
    prob = e / e.sum(axis=1, keepdims=True)

    def iou(a, b):
        ix = max(0.0, min(a[2], b[2]) - max(a[0], b[0]))
        iy = max(0.0, min(a[3], b[3]) - max(a[1], b[1]))
        inter = ix * iy
        union = (a[2] - a[0]) * (a[3] - a[1]) + (b[2] - b[0]) * (b[3] - b[1]) - inter
        return inter / union if union > 0 else 0.0

    kept = []
    for c in (1, 2):
        cand = sorted([p for p in range(P) if prob[p, c] > score_threshold], key=lambda p: -prob[p, c])
        chosen = []
        for p in cand:
            if all(iou(boxes[p], boxes[q]) <= nms_iou for q in chosen):
                chosen.append(p)
        kept += [(float(prob[p, c]), c, p) for p in chosen]
    kept.sort(key=lambda t: -t[0])
    kept = kept[:max_hands]
    out = []
    for score, c, p in kept:
        m = 1.0 / (1.0 + np.exp(-(proto @ coeff[p])))
        ys = (np.arange(HP) + 0.5) / HP
        xs = (np.arange(WP) + 0.5) / WP
        inside = (xs[None, :] >= boxes[p, 0]) & (xs[None, :] < boxes[p, 2]) & (ys[:, None] >= boxes[p, 1]) & (ys[:, None] < boxes[p, 3])
        m = np.where(inside, m, 0.0)
        out.append(
            {
                "prior": p,
                "side": "left" if c == 1 else "right",
                "score": score,
                "box": [float(v) for v in boxes[p]],
                "mask": [float(v) for v in m.reshape(-1)],
            }
        )
    return out


def yolact():
    priors, loc, conf, coeff, proto, corr = yolact_tensors()
    consts = {
        "loc": loc[None],
        "conf": conf[None],
        "mask_coeff": coeff[None],
        "proto": proto[None],
        "priors": priors,
        "correspondence": corr[None],
    }
    nodes = [
        helper.make_node("ReduceMean", ["image"], ["mean"], keepdims=0),
        helper.make_node("Mul", ["mean", "zero"], ["dummy"]),
    ]
    inits = [numpy_helper.from_array(np.array(0.0, dtype=np.float32), "zero")]
    outputs = []
    for name, value in consts.items():
        inits.append(numpy_helper.from_array(value.astype(np.float32), name + "_const"))
        nodes.append(helper.make_node("Add", [name + "_const", "dummy"], [name]))
        outputs.append(helper.make_tensor_value_info(name, TensorProto.FLOAT, list(value.shape)))
    graph = helper.make_graph(nodes, "yolact", [image_input()], outputs, initializer=inits)
    save(graph, "detector_yolact.onnx")
    expected = {
        "score_threshold": 0.5,
        "nms_iou": 0.5,
        "max_hands": 2,
        "mask_width": WP,
        "mask_height": HP,
        "detections": reference_decode(priors, loc, conf, coeff, proto),
    }
    with open(os.path.join(OUT, "detector_yolact_expected.json"), "w") as f:
        json.dump(expected, f, indent=1)
        f.write("\n")


if __name__ == "__main__":
    os.makedirs(OUT, exist_ok=True)
    dense("detector_dense.onnx", 3)
    dense("detector_bad_logits.onnx", 2)
    dense("detector_fixed_64x48.onnx", 3, 48, 64)
    log_corr()
    dangling_output()
    rgbd()
    yolact()
    print("wrote fixtures to", os.path.normpath(OUT))
