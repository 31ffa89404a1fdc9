#!/usr/bin/env python3
"""Takes Google's MediaPipe Hands TFLite models out of the `mediapipe` PyPI wheel and rewrites them,
weights unchanged, into float32 graphs that tract-tflite 0.23.9 (sharpy-landmarks) runs correctly.

What the rewrite does, and nothing else:

- DEQUANTIZE: the wheel's models store every weight as a float16 constant that feeds a
  DEQUANTIZE op whose float32 output the convolutions read. tract-tflite has no DEQUANTIZE. Each
  float16 constant is widened to float32 (exact: every float16 is a float32) into a new buffer,
  attached to the DEQUANTIZE's output tensor, which thereby becomes the float32 constant its
  consumers already read; the DEQUANTIZE op, its float16 tensor and its float16 buffer go.
- PRELU (palm detection): tract-tflite has RELU, SUB, MUL and ADD but neither PRELU nor NEG, so
  each `y = PRELU(x, alpha)` becomes `r = RELU(x); d = SUB(x, r); m = MUL(d, alpha);
  y = ADD(r, m)`. This is exact in float arithmetic: r and d are x or 0, so m and y are exactly
  what PRELU computes. alpha keeps its [1, 1, C] shape and broadcasts over the NHWC x.
- MEAN (hand landmark, the global average pooling): tract-tflite 0.23.9 loads MEAN but computes
  it as a sum times 1/N through tract's `quant::scale`, which rounds to an integer even on float32,
  so every landmark output came out wrong. Each `y = MEAN(x, axes)` becomes
  `s = SUM(x, axes); y = DIV(s, N)` (same keep_dims; N the number of values reduced, a float32
  constant), which is how TFLite's reference kernel computes it; the outputs then agree to float
  rounding (about 1e-7 relative) instead of exactly.
- Tensors, buffers and operator codes that nothing uses any more are removed and the indices
  renumbered. The model's metadata (min_runtime_version, reduced_precision_support,
  TFLITE_METADATA) and the zip of associated files appended after the flatbuffer
  (labels.txt / handedness.txt) are carried over unchanged.

The script then runs the original and the rewritten model side by side in a TFLite interpreter
from PyPI (ai-edge-litert, else tflite-runtime, else tensorflow) on a seeded random input and on
an image, with the default (XNNPACK) kernels and with the reference kernels, and prints the
largest absolute difference of every output: 0 for the palm models (the rewrite is exact
there), float rounding (about 1e-5 on landmark values up to ~200) for the landmark models.

Outputs in OUT (default models/mediapipe): palm_detection_full.tflite, palm_detection_lite.tflite
(unless --skip-palm-lite), hand_landmark_full.tflite, hand_landmark_lite.tflite, SOURCES.md
(provenance, hashes, op counts, verification) and LICENSE (Apache-2.0 from the wheel + NOTICE).

Usage (a venv outside the repository):
    python3 -m venv /tmp/mpvenv
    /tmp/mpvenv/bin/pip install numpy flatbuffers ai-edge-litert pillow
    /tmp/mpvenv/bin/python tools/mediapipe_models.py --out models/mediapipe [--wheel PATH]
        [--image PHOTO.png]

Without --wheel it runs `pip download --no-deps mediapipe==0.10.14` for CPython 3.11 on
manylinux x86_64 (the models are the same in every platform's wheel). Rerunning it on the same
wheel writes byte-identical files.
"""
from __future__ import annotations

import argparse
import collections
import hashlib
import importlib.util
import io
import subprocess
import sys
import tempfile
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

try:
    import numpy as np
except ImportError:  # pragma: no cover - depends on the environment
    sys.exit("error: numpy is required (pip install numpy flatbuffers ai-edge-litert pillow)")
try:
    import flatbuffers
except ImportError:  # pragma: no cover
    sys.exit("error: flatbuffers is required (pip install flatbuffers)")

MEDIAPIPE_VERSION = "0.10.14"
SCHEMA_IN_WHEEL = "mediapipe/tasks/metadata/schema_py_generated.py"
LICENCE_IN_WHEEL = f"mediapipe-{MEDIAPIPE_VERSION}.dist-info/LICENSE"


@dataclass
class ModelSpec:
    out_name: str
    wheel_path: str
    role: str
    optional: bool = False


MODELS = [
    ModelSpec(
        "palm_detection_full.tflite",
        "mediapipe/modules/palm_detection/palm_detection_full.tflite",
        "palm detector, model_complexity=1",
    ),
    ModelSpec(
        "palm_detection_lite.tflite",
        "mediapipe/modules/palm_detection/palm_detection_lite.tflite",
        "palm detector, model_complexity=0",
        optional=True,
    ),
    ModelSpec(
        "hand_landmark_full.tflite",
        "mediapipe/modules/hand_landmark/hand_landmark_full.tflite",
        "hand landmarks, model_complexity=1",
    ),
    ModelSpec(
        "hand_landmark_lite.tflite",
        "mediapipe/modules/hand_landmark/hand_landmark_lite.tflite",
        "hand landmarks, model_complexity=0",
    ),
]


class ToolError(Exception):
    """An error the user can act on; printed without a traceback."""


def sha256(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


# --------------------------------------------------------------------------------------------
# The wheel


def download_wheel(dest: Path) -> Path:
    """`pip download`s the manylinux x86_64 CPython 3.11 wheel of mediapipe into dest."""
    cmd = [
        sys.executable, "-m", "pip", "download", "--no-deps",
        f"mediapipe=={MEDIAPIPE_VERSION}",
        "--only-binary=:all:", "--implementation", "cp", "--python-version", "3.11",
        "--abi", "cp311", "--platform", "manylinux_2_17_x86_64", "-d", str(dest),
    ]
    print("$ " + " ".join(cmd), flush=True)
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise ToolError(
            f"pip download failed (exit {proc.returncode}):\n{proc.stderr.strip()}\n"
            "Pass a wheel you already have with --wheel PATH."
        )
    wheels = sorted(dest.glob(f"mediapipe-{MEDIAPIPE_VERSION}-*.whl"))
    if not wheels:
        raise ToolError(f"pip download succeeded but left no mediapipe wheel in {dest}")
    return wheels[0]


def load_schema(wheel: zipfile.ZipFile, tmp: Path):
    """Imports TFLite's flatbuffers schema (object API) that the wheel ships."""
    try:
        src = wheel.read(SCHEMA_IN_WHEEL)
    except KeyError:
        raise ToolError(f"{SCHEMA_IN_WHEEL} is not in the wheel; is it mediapipe {MEDIAPIPE_VERSION}?")
    path = tmp / "tflite_schema_py_generated.py"
    path.write_bytes(src)
    spec = importlib.util.spec_from_file_location("tflite_schema_py_generated", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


# --------------------------------------------------------------------------------------------
# The rewrite


@dataclass
class RewriteReport:
    ops_before: collections.Counter = field(default_factory=collections.Counter)
    ops_after: collections.Counter = field(default_factory=collections.Counter)
    dequantize_removed: int = 0
    prelu_decomposed: int = 0
    mean_decomposed: int = 0
    tensors_before: int = 0
    tensors_after: int = 0
    buffers_before: int = 0
    buffers_after: int = 0
    metadata: list = field(default_factory=list)
    associated_files: list = field(default_factory=list)
    inputs: list = field(default_factory=list)   # (name, shape, dtype)
    outputs: list = field(default_factory=list)  # (name, shape, dtype) in subgraph output order


class Rewriter:
    def __init__(self, schema):
        self.s = schema
        self.op_names = {v: k for k, v in vars(schema.BuiltinOperator).items() if not k.startswith("_")}
        self.type_names = {v: k for k, v in vars(schema.TensorType).items() if not k.startswith("_")}

    # TFLite's own rule (GetBuiltinCode): the larger of the two fields is the code.
    @staticmethod
    def code_of(opcode) -> int:
        return max(opcode.builtinCode, opcode.deprecatedBuiltinCode)

    def op_code(self, model, op) -> int:
        return self.code_of(model.operatorCodes[op.opcodeIndex])

    def op_counts(self, model) -> collections.Counter:
        counts = collections.Counter()
        for graph in model.subgraphs:
            for op in graph.operators or []:
                code = self.op_code(model, op)
                if self.op_names.get(code) == "CUSTOM":
                    counts["CUSTOM:" + model.operatorCodes[op.opcodeIndex].customCode.decode()] += 1
                else:
                    counts[self.op_names.get(code, str(code))] += 1
        return counts

    def opcode_index(self, model, code: int) -> int:
        """Index of builtin `code` in operator_codes, appending it when absent."""
        for i, opcode in enumerate(model.operatorCodes):
            if self.code_of(opcode) == code and not opcode.customCode:
                return i
        opcode = self.s.OperatorCodeT()
        opcode.builtinCode = code
        # Codes above 127 do not fit the old int8 field, which then holds
        # PLACEHOLDER_FOR_GREATER_OP_CODES (127).
        opcode.deprecatedBuiltinCode = code if code < 127 else 127
        opcode.version = 1
        model.operatorCodes.append(opcode)
        return len(model.operatorCodes) - 1

    def describe_io(self, graph, indices):
        out = []
        for i in indices:
            t = graph.tensors[i]
            out.append((t.name.decode(), [int(d) for d in t.shape], self.type_names[t.type]))
        return out

    def rewrite(self, data: bytes) -> tuple[bytes, RewriteReport]:
        s = self.s
        model = s.ModelT.InitFromObj(s.Model.GetRootAsModel(data, 0))
        rep = RewriteReport()
        rep.ops_before = self.op_counts(model)
        rep.tensors_before = sum(len(g.tensors) for g in model.subgraphs)
        rep.buffers_before = len(model.buffers)
        B = s.BuiltinOperator

        for graph in model.subgraphs:
            dead_tensors = self._remove_dequantize(model, graph, rep)
            self._decompose_prelu(model, graph, rep)
            self._decompose_mean(model, graph, rep)
            self._drop_tensors(model, graph, dead_tensors)
        self._drop_unused_opcodes(model)
        self._drop_unused_buffers(model)

        leftover = {B.DEQUANTIZE, B.PRELU, B.MEAN} & {self.op_code(model, op) for g in model.subgraphs for op in g.operators}
        assert not leftover, leftover
        rep.ops_after = self.op_counts(model)
        rep.tensors_after = sum(len(g.tensors) for g in model.subgraphs)
        rep.buffers_after = len(model.buffers)
        rep.metadata = [m.name.decode() for m in model.metadata or []]
        rep.inputs = self.describe_io(model.subgraphs[0], model.subgraphs[0].inputs)
        rep.outputs = self.describe_io(model.subgraphs[0], model.subgraphs[0].outputs)

        flat = self._pack(model, len(data))
        flat, rep.associated_files = self._carry_associated_files(data, flat)
        return flat, rep

    def _consumers(self, graph) -> dict[int, list[int]]:
        users = collections.defaultdict(list)
        for k, op in enumerate(graph.operators):
            for t in op.inputs if op.inputs is not None else []:
                if t >= 0:
                    users[int(t)].append(k)
        return users

    def _remove_dequantize(self, model, graph, rep) -> set[int]:
        """Turns every float16 -> float32 DEQUANTIZE of a constant into a float32 constant."""
        s = self.s
        users = self._consumers(graph)
        dead_ops, dead_tensors = set(), set()
        for k, op in enumerate(graph.operators):
            if self.op_code(model, op) != s.BuiltinOperator.DEQUANTIZE:
                continue
            src, dst = int(op.inputs[0]), int(op.outputs[0])
            t_src, t_dst = graph.tensors[src], graph.tensors[dst]
            where = f"DEQUANTIZE {t_src.name.decode()} -> {t_dst.name.decode()}"
            if t_src.type != s.TensorType.FLOAT16 or t_dst.type != s.TensorType.FLOAT32:
                raise ToolError(
                    f"{where}: only float16 -> float32 is handled, found "
                    f"{self.type_names[t_src.type]} -> {self.type_names[t_dst.type]}"
                )
            raw = model.buffers[t_src.buffer].data
            if t_src.buffer == 0 or raw is None or len(raw) == 0:
                raise ToolError(f"{where}: the float16 input is not a constant")
            if users[src] != [k]:
                raise ToolError(f"{where}: the float16 constant has other consumers: ops {users[src]}")
            if dst in list(graph.outputs):
                raise ToolError(f"{where}: the dequantized tensor is a graph output")
            values = np.frombuffer(np.asarray(raw, dtype=np.uint8).tobytes(), dtype="<f2")
            if values.size != int(np.prod(t_dst.shape)) or list(t_src.shape) != list(t_dst.shape):
                raise ToolError(f"{where}: shape {list(t_src.shape)} / {list(t_dst.shape)} vs {values.size} values")
            widened = values.astype("<f4")
            assert np.array_equal(widened.astype("<f2").view(np.uint16), values.view(np.uint16))
            buf = s.BufferT()
            buf.data = np.frombuffer(widened.tobytes(), dtype=np.uint8)
            model.buffers.append(buf)
            t_dst.buffer = len(model.buffers) - 1
            dead_ops.add(k)
            dead_tensors.add(src)
        graph.operators = [op for k, op in enumerate(graph.operators) if k not in dead_ops]
        rep.dequantize_removed += len(dead_ops)
        return dead_tensors

    def _new_tensor(self, graph, like, name: str) -> int:
        t = self.s.TensorT()
        t.shape = list(like.shape)
        if like.shapeSignature is not None:
            t.shapeSignature = list(like.shapeSignature)
        t.type = self.s.TensorType.FLOAT32
        t.buffer = 0
        t.name = name.encode()
        graph.tensors.append(t)
        return len(graph.tensors) - 1

    def _op(self, model, code, options_type, options, inputs, output):
        op = self.s.OperatorT()
        op.opcodeIndex = self.opcode_index(model, code)
        op.inputs = list(inputs)
        op.outputs = [output]
        op.builtinOptionsType = options_type
        op.builtinOptions = options
        return op

    def _replace_ops(self, model, graph, code, replace) -> int:
        """Puts replace(op)'s operators in place of each operator of `code`, in order; returns
        how many were replaced."""
        new_ops, replaced = [], 0
        for op in graph.operators:
            if self.op_code(model, op) != code:
                new_ops.append(op)
                continue
            new_ops += replace(op)
            replaced += 1
        graph.operators = new_ops
        return replaced

    def _decompose_prelu(self, model, graph, rep):
        """y = PRELU(x, a)  ->  r = RELU(x); d = SUB(x, r); m = MUL(d, a); y = ADD(r, m)."""
        s = self.s
        B, O = s.BuiltinOperator, s.BuiltinOptions

        def replace(op):
            x, alpha = (int(i) for i in op.inputs)
            y = int(op.outputs[0])
            tx, ta, ty = graph.tensors[x], graph.tensors[alpha], graph.tensors[y]
            where = f"PRELU -> {ty.name.decode()}"
            if tx.type != s.TensorType.FLOAT32 or ta.type != s.TensorType.FLOAT32:
                raise ToolError(f"{where}: only float32 PRELU is handled")
            if ta.buffer == 0 or model.buffers[ta.buffer].data is None:
                raise ToolError(f"{where}: alpha is not a constant")
            # TFLite and tract broadcast trailing-aligned; alpha must match x's last dims.
            xs, as_ = list(tx.shape), list(ta.shape)
            if len(as_) > len(xs) or any(a not in (1, b) for a, b in zip(as_[::-1], xs[::-1])):
                raise ToolError(f"{where}: alpha {as_} does not broadcast to x {xs}")
            base = ty.name.decode()
            r = self._new_tensor(graph, tx, base + "/prelu_relu")
            d = self._new_tensor(graph, tx, base + "/prelu_neg_part")
            m = self._new_tensor(graph, tx, base + "/prelu_scaled")
            relu = self.s.OperatorT()
            relu.opcodeIndex = self.opcode_index(model, B.RELU)
            relu.inputs, relu.outputs = [x], [r]
            return [
                relu,
                self._op(model, B.SUB, O.SubOptions, s.SubOptionsT(), [x, r], d),
                self._op(model, B.MUL, O.MulOptions, s.MulOptionsT(), [d, alpha], m),
                self._op(model, B.ADD, O.AddOptions, s.AddOptionsT(), [r, m], y),
            ]

        rep.prelu_decomposed += self._replace_ops(model, graph, B.PRELU, replace)

    def _constant(self, model, graph, name: str, values: np.ndarray) -> int:
        """A new float32 constant tensor holding values (its own buffer)."""
        buf = self.s.BufferT()
        buf.data = np.frombuffer(np.ascontiguousarray(values, dtype="<f4").tobytes(), dtype=np.uint8)
        model.buffers.append(buf)
        t = self.s.TensorT()
        t.shape = list(values.shape)
        t.type = self.s.TensorType.FLOAT32
        t.buffer = len(model.buffers) - 1
        t.name = name.encode()
        graph.tensors.append(t)
        return len(graph.tensors) - 1

    def _decompose_mean(self, model, graph, rep):
        """y = MEAN(x, axes)  ->  s = SUM(x, axes); y = DIV(s, N), N the count of reduced values.

        tract-tflite 0.23.9 builds MEAN as a sum times 1/N through tract's `quant::scale`, which
        rounds its result to an integer even for float32 (scale_by: round_ties_to_even), so the
        hand landmark model's global average pooling came out rounded and every output wrong.
        SUM and DIV are loaded correctly. TFLite's reference MEAN is also sum / N.
        """
        s = self.s
        B, O = s.BuiltinOperator, s.BuiltinOptions

        def replace(op):
            x, axes_t = (int(i) for i in op.inputs)
            y = int(op.outputs[0])
            tx, ta, ty = graph.tensors[x], graph.tensors[axes_t], graph.tensors[y]
            where = f"MEAN -> {ty.name.decode()}"
            if tx.type != s.TensorType.FLOAT32:
                raise ToolError(f"{where}: only float32 MEAN is handled")
            raw = model.buffers[ta.buffer].data
            if ta.buffer == 0 or raw is None or ta.type != s.TensorType.INT32:
                raise ToolError(f"{where}: the axes are not an int32 constant")
            axes = np.frombuffer(np.asarray(raw, dtype=np.uint8).tobytes(), dtype="<i4")
            shape = [int(d) for d in tx.shape]
            if any(d <= 0 for d in shape):
                raise ToolError(f"{where}: input shape {shape} is not static")
            count = int(np.prod([shape[int(a) % len(shape)] for a in axes]))
            summed = self._new_tensor(graph, ty, ty.name.decode() + "/mean_sum")
            divisor = self._constant(model, graph, ty.name.decode() + "/mean_count", np.array(count, "<f4"))
            sum_op = self._op(model, B.SUM, O.ReducerOptions, op.builtinOptions, [x, axes_t], summed)
            return [
                sum_op,
                self._op(model, B.DIV, O.DivOptions, s.DivOptionsT(), [summed, divisor], y),
            ]

        rep.mean_decomposed += self._replace_ops(model, graph, B.MEAN, replace)

    def _drop_tensors(self, model, graph, dead: set[int]):
        if not dead:
            return
        remap, kept = {}, []
        for i, t in enumerate(graph.tensors):
            if i not in dead:
                remap[i] = len(kept)
                kept.append(t)

        def fix(indices):
            if indices is None:
                return None
            out = []
            for i in indices:
                i = int(i)
                if i in dead:
                    raise ToolError(f"internal: dropped tensor {i} is still referenced")
                out.append(remap[i] if i >= 0 else i)
            return out

        for op in graph.operators:
            op.inputs, op.outputs = fix(op.inputs), fix(op.outputs)
            op.intermediates = fix(op.intermediates)
        graph.inputs, graph.outputs = fix(graph.inputs), fix(graph.outputs)
        graph.tensors = kept
        for sig in model.signatureDefs or []:
            for tmap in (sig.inputs or []) + (sig.outputs or []):
                tmap.tensorIndex = remap[tmap.tensorIndex]

    def _drop_unused_opcodes(self, model):
        used = sorted({op.opcodeIndex for g in model.subgraphs for op in g.operators})
        remap = {old: new for new, old in enumerate(used)}
        model.operatorCodes = [model.operatorCodes[i] for i in used]
        for g in model.subgraphs:
            for op in g.operators:
                op.opcodeIndex = remap[op.opcodeIndex]

    def _drop_unused_buffers(self, model):
        used = {0}  # buffer 0 is TFLite's empty sentinel and stays first
        for g in model.subgraphs:
            used |= {t.buffer for t in g.tensors}
        used |= {m.buffer for m in model.metadata or []}
        order = sorted(used)
        remap = {old: new for new, old in enumerate(order)}
        model.buffers = [model.buffers[i] for i in order]
        for g in model.subgraphs:
            for t in g.tensors:
                t.buffer = remap[t.buffer]
        for m in model.metadata or []:
            m.buffer = remap[m.buffer]

    def _pack(self, model, size_hint: int) -> bytes:
        schema = self.s

        class AlignedBufferT(schema.BufferT):
            """Packs buffer bytes 16-byte aligned, as TFLite's converter does."""

            def Pack(self, builder):
                data = None
                if self.data is not None:
                    payload = np.asarray(self.data, dtype=np.uint8).tobytes()
                    builder.StartVector(1, len(payload), 16)
                    builder.head -= len(payload)
                    builder.Bytes[builder.head:builder.head + len(payload)] = payload
                    data = builder.EndVector()
                schema.BufferStart(builder)
                if data is not None:
                    schema.BufferAddData(builder, data)
                schema.BufferAddOffset(builder, self.offset)
                schema.BufferAddSize(builder, self.size)
                return schema.BufferEnd(builder)

        for b in model.buffers:
            b.__class__ = AlignedBufferT
        builder = flatbuffers.Builder(2 * size_hint + 1024)
        builder.Finish(model.Pack(builder), file_identifier=b"TFL3")
        return bytes(builder.Output())

    @staticmethod
    def _carry_associated_files(original: bytes, flat: bytes) -> tuple[bytes, list[str]]:
        """Re-appends the zip of associated files (labels) that follows the original flatbuffer."""
        src = io.BytesIO(original)
        if not zipfile.is_zipfile(src):
            return flat, []
        out = io.BytesIO(flat)
        names = []
        with zipfile.ZipFile(src) as zin, zipfile.ZipFile(out, "a") as zout:
            for info in zin.infolist():
                copy = zipfile.ZipInfo(info.filename, date_time=info.date_time)
                copy.compress_type = info.compress_type
                copy.external_attr = info.external_attr
                zout.writestr(copy, zin.read(info))
                names.append(info.filename)
        return out.getvalue(), names


# --------------------------------------------------------------------------------------------
# Verification


def find_interpreter():
    """(name, make(model_bytes, reference_kernels) -> Interpreter) from whichever package is present."""
    candidates = [
        ("ai-edge-litert", "ai_edge_litert.interpreter"),
        ("tflite-runtime", "tflite_runtime.interpreter"),
        ("tensorflow", "tensorflow.lite"),
    ]
    for dist, module_name in candidates:
        try:
            module = importlib.import_module(module_name)
        except ImportError:
            continue
        Interpreter = module.Interpreter
        resolver = getattr(module, "OpResolverType", None)
        if resolver is None and hasattr(module, "experimental"):
            resolver = getattr(module.experimental, "OpResolverType", None)

        def make(content: bytes, reference: bool, Interpreter=Interpreter, resolver=resolver):
            kwargs = {"model_content": content}
            if reference:
                if resolver is None:
                    return None
                kwargs["experimental_op_resolver_type"] = resolver.BUILTIN_WITHOUT_DEFAULT_DELEGATES
            interp = Interpreter(**kwargs)
            interp.allocate_tensors()
            return interp

        return dist, make
    raise ToolError(
        "no TFLite interpreter found to verify the rewrite: pip install ai-edge-litert "
        "(or tflite-runtime / tensorflow-cpu), or pass --no-verify"
    )


def run(interp, x):
    inp = interp.get_input_details()[0]
    interp.set_tensor(inp["index"], x)
    interp.invoke()
    return {d["name"]: interp.get_tensor(d["index"]).copy() for d in interp.get_output_details()}


def letterbox(image_path: Path | None, h: int, w: int) -> tuple[np.ndarray, str]:
    """The image fitted into h x w with black bars, RGB in [0, 1] (MediaPipe's input range)."""
    if image_path is None:
        yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
        img = np.stack([
            0.5 + 0.5 * np.sin(xx / 9.0) * np.cos(yy / 13.0),
            np.clip((xx + yy) / (h + w), 0, 1),
            np.exp(-(((xx - w * 0.6) ** 2 + (yy - h * 0.4) ** 2) / (2 * (0.15 * w) ** 2))),
        ], axis=-1)
        return img[None].astype(np.float32), "synthetic smooth pattern"
    try:
        from PIL import Image
    except ImportError:
        raise ToolError("--image needs pillow (pip install pillow)")
    im = Image.open(image_path).convert("RGB")
    scale = min(w / im.width, h / im.height)
    nw, nh = max(1, round(im.width * scale)), max(1, round(im.height * scale))
    canvas = Image.new("RGB", (w, h))
    canvas.paste(im.resize((nw, nh), Image.BILINEAR), ((w - nw) // 2, (h - nh) // 2))
    arr = np.asarray(canvas, dtype=np.float32) / 255.0
    return arr[None], f"{image_path.name} letterboxed"


def verify(make, original: bytes, rewritten: bytes, image: Path | None) -> list[dict]:
    """Runs both models on the same inputs; returns one row per (kernels, input, output)."""
    rows = []
    for kernels, reference in (("XNNPACK", False), ("reference", True)):
        a, b = make(original, reference), make(rewritten, reference)
        if a is None:
            continue
        inp = a.get_input_details()[0]
        _, h, w, c = (int(v) for v in inp["shape"])
        rng = np.random.default_rng(0)
        photo, photo_label = letterbox(image, h, w)
        inputs = [
            ("uniform [0,1) seed 0", rng.random((1, h, w, c), dtype=np.float32)),
            (photo_label, photo),
        ]
        for label, x in inputs:
            ya, yb = run(a, x), run(b, x)
            if ya.keys() != yb.keys():
                raise ToolError(f"output names differ: {sorted(ya)} vs {sorted(yb)}")
            for name in ya:
                diff = float(np.max(np.abs(ya[name].astype(np.float64) - yb[name].astype(np.float64))))
                rows.append({"kernels": kernels, "input": label, "output": name,
                             "max_abs_diff": diff, "max_abs_value": float(np.max(np.abs(ya[name])))})
    return rows


# --------------------------------------------------------------------------------------------
# Main


def fmt_counts(counts: collections.Counter) -> str:
    return ", ".join(f"{k} {v}" for k, v in sorted(counts.items(), key=lambda kv: (-kv[1], kv[0])))


def write_sources(out: Path, wheel_name: str, wheel_sha: str, entries: list[dict], interp_name: str | None):
    lines = [
        "# MediaPipe Hands models: provenance",
        "",
        "Written by `tools/mediapipe_models.py` (rerun it to regenerate this folder). The models are",
        "Google's MediaPipe Hands TFLite models taken from the PyPI wheel below; their weights are",
        "unmodified, converted from float16 to float32; PRELU is decomposed into RELU/SUB/MUL/ADD",
        "and MEAN into SUM/DIV, so that tract-tflite 0.23.9 loads and runs them correctly (see the",
        "script's docstring).",
        "Licence: Apache-2.0, see `LICENSE` in this folder.",
        "",
        f"- Wheel: `{wheel_name}`",
        f"- Wheel SHA-256: `{wheel_sha}`",
        "",
        "| file | derived from (path in wheel) | original SHA-256 | rewritten SHA-256 | bytes (orig → new) | rewrite | ops before | ops after |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for e in entries:
        r = e["report"]
        what = f"{r.dequantize_removed} DEQUANTIZE (float16 weights → float32 constants) removed"
        if r.prelu_decomposed:
            what += f"; {r.prelu_decomposed} PRELU → RELU, SUB, MUL, ADD"
        if r.mean_decomposed:
            what += f"; {r.mean_decomposed} MEAN → SUM, DIV (tract-tflite 0.23.9 rounds float MEAN)"
        lines.append(
            f"| `{e['spec'].out_name}` | `{e['spec'].wheel_path}` | `{e['orig_sha']}` | `{e['new_sha']}` "
            f"| {e['orig_size']:,} → {e['new_size']:,} | {what} "
            f"| {sum(r.ops_before.values())}: {fmt_counts(r.ops_before)} "
            f"| {sum(r.ops_after.values())}: {fmt_counts(r.ops_after)} |"
        )
    lines += ["", "## Inputs and outputs (subgraph order)", ""]
    for e in entries:
        r = e["report"]
        lines.append(f"- `{e['spec'].out_name}` ({e['spec'].role}):")
        for name, shape, dtype in r.inputs:
            lines.append(f"  - input `{name}` {shape} {dtype.lower()}, RGB in [0, 1]")
        for k, (name, shape, dtype) in enumerate(r.outputs):
            lines.append(f"  - output {k} `{name}` {shape} {dtype.lower()}")
        lines.append(f"  - metadata kept: {', '.join(r.metadata) or 'none'}; associated files kept: "
                     f"{', '.join(r.associated_files) or 'none'}")
    lines += [
        "",
        "Meaning of the outputs, from MediaPipe's graphs: palm detection output 0 holds the 2016",
        "anchors' box and 7 keypoint regressions (18 values), output 1 their raw score logits.",
        "Hand landmark output 0 is the 21 landmarks (x, y, z) in 224×224 input pixels, output 1 the",
        "hand-presence score, output 2 the handedness score (both already passed through a",
        "sigmoid), output 3 the 21 world landmarks in metres. (The models' TFLITE_METADATA lists the",
        "landmark outputs in another order; MediaPipe's own graph splits them in subgraph order.)",
        "",
        "## Verification",
        "",
    ]
    if interp_name is None:
        lines.append("Not verified in the run that wrote this file (`--no-verify`).")
    else:
        lines += [
            f"Original and rewritten models run side by side in {interp_name}'s interpreter on the same",
            "inputs; the largest absolute difference over each output:",
            "",
            "| file | kernels | input | output | max \\|Δ\\| | max \\|value\\| |",
            "|---|---|---|---|---|---|",
        ]
        for e in entries:
            for row in e["verify"]:
                lines.append(
                    f"| `{e['spec'].out_name}` | {row['kernels']} | {row['input']} | `{row['output']}` "
                    f"| {row['max_abs_diff']:.3g} | {row['max_abs_value']:.4g} |"
                )
    (out / "SOURCES.md").write_text("\n".join(lines) + "\n")


NOTICE = """
------------------------------------------------------------------------------------------------
NOTICE

The .tflite files in this folder are Google's MediaPipe Hands models (palm detection and hand
landmark, full and lite), Copyright The MediaPipe Authors, distributed under the Apache License,
Version 2.0 above. They were taken from the mediapipe {version} wheel on PyPI ({wheel}).
Their weights are unmodified: the float16 weight constants were converted to float32 (an exact
conversion) and their DEQUANTIZE ops removed, each PRELU op was replaced by the equivalent
RELU, SUB, MUL and ADD ops and each MEAN op by the equivalent SUM and DIV ops, so that the models
load and run correctly in tract-tflite. The conversion is done by
tools/mediapipe_models.py in this repository; SOURCES.md records the hashes of the original and
converted files.
"""


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", type=Path, default=Path("models/mediapipe"), help="output folder")
    ap.add_argument("--wheel", type=Path, help=f"a mediapipe-{MEDIAPIPE_VERSION} wheel (else pip download)")
    ap.add_argument("--image", type=Path, help="a photo for the second verification input "
                    "(default: a synthetic pattern)")
    ap.add_argument("--skip-palm-lite", action="store_true", help="do not write palm_detection_lite")
    ap.add_argument("--no-verify", action="store_true", help="skip the interpreter comparison")
    args = ap.parse_args(argv)

    if args.image is not None and not args.image.is_file():
        raise ToolError(f"--image {args.image}: no such file")
    with tempfile.TemporaryDirectory(prefix="mediapipe_models_") as tmp_name:
        tmp = Path(tmp_name)
        if args.wheel is not None:
            if not args.wheel.is_file():
                raise ToolError(f"--wheel {args.wheel}: no such file")
            wheel_path = args.wheel
        else:
            wheel_path = download_wheel(tmp)
        wheel_bytes = wheel_path.read_bytes()
        wheel_sha = sha256(wheel_bytes)
        print(f"wheel {wheel_path.name}  sha256 {wheel_sha}")
        try:
            wheel = zipfile.ZipFile(io.BytesIO(wheel_bytes))
        except zipfile.BadZipFile:
            raise ToolError(f"{wheel_path} is not a wheel (zip)")
        schema = load_schema(wheel, tmp)
        rewriter = Rewriter(schema)
        interp_name, make = (None, None) if args.no_verify else find_interpreter()
        if interp_name:
            print(f"verifying with {interp_name}")

        args.out.mkdir(parents=True, exist_ok=True)
        entries = []
        for spec in MODELS:
            if spec.out_name == "palm_detection_lite.tflite" and args.skip_palm_lite:
                continue
            try:
                original = wheel.read(spec.wheel_path)
            except KeyError:
                if spec.optional:
                    print(f"{spec.wheel_path}: not in the wheel, skipped")
                    continue
                raise ToolError(f"{spec.wheel_path} is not in {wheel_path.name}")
            rewritten, report = rewriter.rewrite(original)
            entry = {"spec": spec, "report": report, "orig_sha": sha256(original),
                     "new_sha": sha256(rewritten), "orig_size": len(original),
                     "new_size": len(rewritten), "verify": []}
            print(f"\n{spec.out_name}  <- {spec.wheel_path}")
            print(f"  original  {len(original):>10,} bytes  sha256 {entry['orig_sha']}")
            print(f"  rewritten {len(rewritten):>10,} bytes  sha256 {entry['new_sha']}")
            print(f"  DEQUANTIZE removed {report.dequantize_removed}, PRELU decomposed {report.prelu_decomposed}, "
                  f"MEAN decomposed {report.mean_decomposed}; "
                  f"tensors {report.tensors_before} -> {report.tensors_after}, "
                  f"buffers {report.buffers_before} -> {report.buffers_after}")
            print(f"  ops before: {fmt_counts(report.ops_before)}")
            print(f"  ops after:  {fmt_counts(report.ops_after)}")
            for name, shape, dtype in report.inputs:
                print(f"  input  {name} {shape} {dtype}")
            for k, (name, shape, dtype) in enumerate(report.outputs):
                print(f"  output {k} {name} {shape} {dtype}")
            print(f"  metadata kept: {report.metadata}; associated files: {report.associated_files}")
            if make is not None:
                entry["verify"] = verify(make, original, rewritten, args.image)
                for row in entry["verify"]:
                    print(f"  verify {row['kernels']:9} {row['input']:28} {row['output']:12} "
                          f"max|diff| {row['max_abs_diff']:.3g}  (max|value| {row['max_abs_value']:.4g})")
                worst = max(row["max_abs_diff"] for row in entry["verify"])
                if worst > 1e-4:
                    raise ToolError(f"{spec.out_name}: rewritten model differs from the original by {worst}")
            (args.out / spec.out_name).write_bytes(rewritten)
            entries.append(entry)

        try:
            licence = wheel.read(LICENCE_IN_WHEEL).decode()
        except KeyError:
            raise ToolError(f"{LICENCE_IN_WHEEL} is not in the wheel")
        (args.out / "LICENSE").write_text(
            licence.rstrip() + "\n" + NOTICE.format(version=MEDIAPIPE_VERSION, wheel=wheel_path.name)
        )
        write_sources(args.out, wheel_path.name, wheel_sha, entries, interp_name)
        print(f"\nwrote {', '.join(e['spec'].out_name for e in entries)}, SOURCES.md, LICENSE to {args.out}")
    return 0


if __name__ == "__main__":
    try:
        sys.exit(main())
    except ToolError as e:
        sys.exit(f"error: {e}")
