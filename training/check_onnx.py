"""Checks an exported dense-detector ONNX file.

1. The contract: input ``image`` [1,3,H,W] (RGB) or ``image`` and ``depth`` [1,1,H,W] (RGB-D);
   outputs ``logits`` and ``correspondence`` [1,3,H,W].
2. PyTorch (the checkpoint) vs onnxruntime on seeded random and real-looking inputs: max |diff|
   must be ≤ 1e-4 for both outputs.
3. If a tract-based checker is given (``--tract-bin``, a program that takes
   ``<model.onnx> <input.npy> <out_dir> [<depth.npy>]`` and writes ``logits.npy`` and ``correspondence.npy``),
   its outputs are compared to onnxruntime's (≤ 1e-4). Without one this step is skipped and says so.

Exit status 1 on any failure.

Example:
  python check_onnx.py --onnx RUN/detector_dense.onnx --checkpoint RUN/last.pt
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile

import numpy as np
import onnx
import onnxruntime as ort

TOL = 1e-4


def contract(path: str):
    """Returns (H, W, rgbd) after checking tensor names and shapes; raises AssertionError otherwise."""
    m = onnx.load(path)
    dims = lambda v: [d.dim_value for d in v.type.tensor_type.shape.dim]  # noqa: E731
    ins = {v.name: dims(v) for v in m.graph.input}
    outs = {v.name: dims(v) for v in m.graph.output}
    assert sorted(ins) in (["image"], ["depth", "image"]), f"inputs {ins}"
    n, c, h, w = ins["image"]
    assert (n, c) == (1, 3) and h > 0 and w > 0, f"image shape {ins['image']}"
    rgbd = "depth" in ins
    assert not rgbd or ins["depth"] == [1, 1, h, w], f"depth shape {ins.get('depth')}"
    for name in ("logits", "correspondence"):
        assert outs.get(name) == [1, 3, h, w], f"{name}: {outs.get(name)}, expected [1,3,{h},{w}]"
    opset = max(o.version for o in m.opset_import if o.domain in ("", "ai.onnx"))
    assert opset >= 13, f"opset {opset}"
    return h, w, rgbd


def main():
    """Runs the checks."""
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--onnx", required=True)
    p.add_argument("--checkpoint", help="compare with PyTorch (needs torch)")
    p.add_argument("--weights", choices=("ema", "model"), default="ema",
                   help="the checkpoint's weights that were exported (export.py --weights)")
    p.add_argument("--tract-bin", help="tract-based checker program (optional)")
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args()

    h, w, rgbd = contract(args.onnx)
    extra = f" + depth [1,1,{h},{w}]" if rgbd else ""
    print(f"contract ok: image [1,3,{h},{w}]{extra} -> logits, correspondence [1,3,{h},{w}]")
    rng = np.random.default_rng(args.seed)
    # A uniform-noise input and a smooth one (closer to images); depth planes in the contract's
    # range [-4, 4].
    smooth = np.kron(rng.random((1, 3, h // 8 + 1, w // 8 + 1)), np.ones((8, 8)))[:, :, :h, :w]
    inputs = [rng.random((1, 3, h, w)).astype(np.float32), smooth.astype(np.float32)]
    depths = [(rng.random((1, 1, h, w)) * 8 - 4).astype(np.float32) if rgbd else None for _ in inputs]
    sess = ort.InferenceSession(args.onnx, providers=["CPUExecutionProvider"])
    ok = True
    feed = lambda x, d: {"image": x, **({"depth": d} if rgbd else {})}  # noqa: E731
    ort_outs = [sess.run(["logits", "correspondence"], feed(x, d)) for x, d in zip(inputs, depths)]

    if args.checkpoint:
        import torch

        from export import load_model

        model = load_model(args.checkpoint, args.weights)
        with torch.no_grad():
            for x, d, (lo, co) in zip(inputs, depths, ort_outs):
                td = None if d is None else torch.from_numpy(d)
                tl, tc = (t.numpy() for t in model(torch.from_numpy(x), td))
                dl, dc = np.abs(tl - lo).max(), np.abs(tc - co).max()
                print(f"torch vs onnxruntime: logits {dl:.2e}, correspondence {dc:.2e}")
                ok &= dl <= TOL and dc <= TOL
    else:
        print("no --checkpoint: PyTorch comparison skipped")

    if args.tract_bin:
        with tempfile.TemporaryDirectory() as tmp:
            for k, (x, d, (lo, co)) in enumerate(zip(inputs, depths, ort_outs)):
                inp = os.path.join(tmp, f"in{k}.npy")
                np.save(inp, x)
                od = os.path.join(tmp, f"out{k}")
                os.makedirs(od)
                cmd = [args.tract_bin, args.onnx, inp, od]
                if d is not None:
                    np.save(os.path.join(tmp, f"depth{k}.npy"), d)
                    cmd.append(os.path.join(tmp, f"depth{k}.npy"))
                subprocess.run(cmd, check=True)
                dl = np.abs(np.load(os.path.join(od, "logits.npy")) - lo).max()
                dc = np.abs(np.load(os.path.join(od, "correspondence.npy")) - co).max()
                print(f"tract vs onnxruntime: logits {dl:.2e}, correspondence {dc:.2e}")
                ok &= dl <= TOL and dc <= TOL
    else:
        print("no --tract-bin: tract comparison skipped (the Rust network node's tests do it)")

    print("PASS" if ok else f"FAIL (tolerance {TOL})")
    sys.exit(0 if ok else 1)


if __name__ == "__main__":
    main()
