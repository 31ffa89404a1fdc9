"""Exports a trained checkpoint to ONNX in sharpy's `dense` layout.

Opset 13, fixed input shape [1,3,H,W], input ``image`` (and ``depth`` [1,1,H,W] for the RGB-D
variant), outputs ``logits`` and ``correspondence`` (no dynamic axes: tract optimises a fixed shape
~3× faster). The exported weights are the moving average (``--weights ema``, the default) or the
raw ones. The model is put in eval mode so BatchNorm uses its running statistics; the file is
checked with ``onnx.checker``.

Example:
  python export.py --checkpoint state/rgbd/last.pt --out ../target/detector_rgbd.onnx
"""

from __future__ import annotations

import argparse

import onnx
import torch

from model import DenseNet


def load_model(checkpoint: str, weights: str = "ema") -> DenseNet:
    """Builds the model from a checkpoint's arguments and loads its weights (eval mode)."""
    ck = torch.load(checkpoint, map_location="cpu", weights_only=False)
    a = ck["args"]
    model = DenseNet(a["width"], a["height"], rgbd=a.get("input") == "rgbd")
    model.load_state_dict(ck[weights] if weights in ck else ck["model"])
    model.exact_doubling = True
    return model.eval()


def name_output_nodes(m: onnx.ModelProto) -> None:
    """Gives the node that produces each graph output the output's name.

    tract (and so the `network` node) names a model's outputs after the nodes producing them, not
    after the graph's output tensors; PyTorch names those nodes ``/Resize_3`` and so on.
    """
    for o in m.graph.output:
        for n in m.graph.node:
            if o.name in n.output:
                for other in m.graph.node:
                    if other is not n and other.name == o.name:
                        other.name = o.name + "_"
                n.name = o.name


def export(model: DenseNet, out: str) -> None:
    """Writes the ONNX file and checks it."""
    dummy = (torch.zeros(1, 3, model.height, model.width),)
    names = ["image"]
    if model.rgbd:
        dummy += (torch.zeros(1, 1, model.height, model.width),)
        names.append("depth")
    torch.onnx.export(model, dummy, out, input_names=names,
                      output_names=["logits", "correspondence"], opset_version=13,
                      do_constant_folding=True, dynamo=False)
    m = onnx.load(out)
    name_output_nodes(m)
    onnx.save(m, out)
    onnx.checker.check_model(m)
    ops = sorted({n.op_type for n in m.graph.node})
    print(f"wrote {out}: opset 13, ops {ops}")


def main():
    """Parses arguments and exports."""
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--checkpoint", required=True)
    p.add_argument("--out", required=True)
    p.add_argument("--weights", choices=("ema", "model"), default="ema",
                   help="the weights' moving average (ema) or the last raw weights (model)")
    args = p.parse_args()
    export(load_model(args.checkpoint, args.weights), args.out)


if __name__ == "__main__":
    main()
