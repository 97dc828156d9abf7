"""ONNX export of a model folder, for game engines (ONNX Runtime, Unity
Sentis/Barracuda, Unreal's NNE).

The graph is built from the model's plain arrays with onnx's helper API
and computes exactly what ``Model.predict`` does (float32 in and out, double
inside: the dual coefficients reach C, and their sum cancels too much for
single precision):

    inputs      [N, d]  the model's inputs in manifest order, this frame
    expressivity [C]    per-channel gain (1 = the training participants')
    face_in     [N, C]  the faces shown last frame (the dynamics' state)
    dt          [1]     this frame's length in s
    channels    [N, C]  the drive: weights in [0, 1], in the manifest's channel order
    face        [N, C]  the faces to show: face_in moved toward the drive by
                        the model's rise / fall constants (dynamics.py);
                        feed it back as next frame's face_in

Inputs are held inside the training span, scaled per channel, passed
through each RBF expansion, multiplied by the expressivity and clipped;
then ``face = face_in + (channels - face_in) (1 - exp(-dt / tau))``, tau
the channel's rise constant where the drive is above the face, else its
fall constant. On the first frame pass ``face_in`` = 0 and a ``dt`` of
1e9 (the face starts at the drive, as offline curves do).
skl2onnx converts scikit-learn objects; a model folder holds none (and its
graph would lack the clamping and gains), hence this direct build.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from exertion.errors import ExertionError
from exertion.io.atomic import atomic_write_bytes

OPSET = 17


def to_onnx(model) -> bytes:
    try:
        import onnx
        from onnx import TensorProto, helper, numpy_helper
    except ImportError:
        raise ExertionError("ONNX export needs the onnx package: pip install onnx") from None

    nodes, inits = [], []

    def const(name, value, dtype=np.float64):
        if not any(t.name == name for t in inits):
            inits.append(numpy_helper.from_array(np.asarray(value, dtype=dtype), name))
        return name

    def node(op, ins, out, **kw):
        nodes.append(helper.make_node(op, ins, [out], **kw))
        return out

    d = len(model.inputs)
    lo = np.where(np.isfinite(model.lo), model.lo, -3e38)
    hi = np.where(np.isfinite(model.hi), model.hi, 3e38)
    xd = node("Cast", ["inputs"], "inputs_f64", to=TensorProto.DOUBLE)
    x = node("Max", [xd, const("lo", lo)], "x_lo")
    x = node("Min", [x, const("hi", hi)], "x")
    cols = []
    for ch, mean, scale, sv, sv2, dual, b, gamma in model._ch:
        xs = node("Div", [node("Sub", [x, const(f"{ch}_mean", mean)], f"{ch}_c"),
                          const(f"{ch}_scale", scale)], f"{ch}_xs")
        x2 = node("ReduceSum", [node("Mul", [xs, xs], f"{ch}_sq"), const("axes1", [1], np.int64)],
                  f"{ch}_x2", keepdims=1)
        cross = node("MatMul", [xs, const(f"{ch}_svT", sv.T)], f"{ch}_cross")
        d2 = node("Sub", [node("Add", [x2, const(f"{ch}_sv2", sv2[None, :])], f"{ch}_n"),
                          node("Mul", [cross, const(f"{ch}_two", 2.0)], f"{ch}_2c")], f"{ch}_d2")
        d2 = node("Max", [d2, const(f"{ch}_zero", 0.0)], f"{ch}_d2p")
        k = node("Exp", [node("Mul", [d2, const(f"{ch}_ng", -gamma)], f"{ch}_e")], f"{ch}_k")
        y = node("Add", [node("MatMul", [k, const(f"{ch}_dual", dual[:, None])], f"{ch}_y0"),
                         const(f"{ch}_b", b)], f"{ch}_y")
        cols.append(y)
    y = node("Concat", cols, "raw", axis=1)
    gain = node("Cast", ["expressivity"], "gain_f64", to=TensorProto.DOUBLE)
    y = node("Mul", [y, gain], "gained")
    y = node("Clip", [y, const("zero", 0.0), const("one", 1.0)], "clipped")
    node("Cast", [y], "channels", to=TensorProto.FLOAT)
    dyn = model.dynamics
    tiny = 1e-9                     # a constant of 0: the face takes the drive at once
    rise = [max(dyn.rise_s.get(ch, 0.0), tiny) for ch in model.channels]
    fall = [max(dyn.fall_s.get(ch, 0.0), tiny) for ch in model.channels]
    face = node("Cast", ["face_in"], "face_f64", to=TensorProto.DOUBLE)
    step = node("Cast", ["dt"], "dt_f64", to=TensorProto.DOUBLE)

    def gain(name, tau):
        e = node("Exp", [node("Neg", [node("Div", [step, const(f"{name}_s", tau)],
                                           f"{name}_r")], f"{name}_nr")], f"{name}_e")
        return node("Sub", [const("one", 1.0), e], f"{name}_g")
    g = node("Where", [node("Greater", [y, face], "rising"), gain("rise", rise),
                       gain("fall", fall)], "g")
    moved = node("Add", [face, node("Mul", [node("Sub", [y, face], "gap"), g], "move")],
                 "moved")
    node("Cast", [moved], "face", to=TensorProto.FLOAT)
    c = len(model.channels)
    graph = helper.make_graph(
        nodes, "exertion_expression",
        [helper.make_tensor_value_info("inputs", TensorProto.FLOAT, ["N", d]),
         helper.make_tensor_value_info("expressivity", TensorProto.FLOAT, [c]),
         helper.make_tensor_value_info("face_in", TensorProto.FLOAT, ["N", c]),
         helper.make_tensor_value_info("dt", TensorProto.FLOAT, [1])],
        [helper.make_tensor_value_info("channels", TensorProto.FLOAT, ["N", c]),
         helper.make_tensor_value_info("face", TensorProto.FLOAT, ["N", c])], inits)
    m = helper.make_model(graph, opset_imports=[helper.make_opsetid("", OPSET)],
                          producer_name="exertion")
    # the lowest IR version the opset needs (8 for opset 17), not the newest
    # onnx knows: a runtime embedded in an engine a year or more old refuses
    # a newer IR ("Unsupported model IR version: 14, max supported IR version: 9")
    m.ir_version = helper.find_min_ir_version_for(list(m.opset_import))
    meta = {"inputs": ",".join(model.inputs), "channels": ",".join(model.channels),
            "rise_s": ",".join(f"{dyn.rise_s.get(ch, 0.0):g}" for ch in model.channels),
            "fall_s": ",".join(f"{dyn.fall_s.get(ch, 0.0):g}" for ch in model.channels),
            "provenance": str(model.provenance)}
    for k_, v in meta.items():
        m.metadata_props.append(onnx.StringStringEntryProto(key=k_, value=v))
    onnx.checker.check_model(m)
    return m.SerializeToString()


def export_onnx(model, path) -> Path:
    path = Path(path)
    atomic_write_bytes(path, to_onnx(model))
    return path
