"""Writes the ONNX fixtures of crates/neural-net/tests/onnx.rs and their expected outputs.

The outputs come from onnx's own reference evaluator (onnx.reference), not from our code,
so the Rust loader is checked against an independent implementation. Not needed to run the
tests (the files are committed); rerun after changing a fixture:

    python3 -m venv /tmp/onnxenv && /tmp/onnxenv/bin/pip install onnx numpy
    /tmp/onnxenv/bin/python crates/neural-net/tests/data/make_onnx.py
"""

import json
import pathlib

import numpy as np
import onnx
from onnx import TensorProto, helper, numpy_helper
from onnx.reference import ReferenceEvaluator

HERE = pathlib.Path(__file__).parent
rng = np.random.default_rng(7)


def w(*shape):
    return rng.normal(0.0, 0.8, size=shape).astype(np.float32)


def save(name, nodes, inits, n_in, n_out):
    graph = helper.make_graph(
        nodes,
        name,
        [helper.make_tensor_value_info("obs", TensorProto.FLOAT, [1, n_in])],
        [helper.make_tensor_value_info("out", TensorProto.FLOAT, [1, n_out])],
        initializer=inits,
    )
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)])
    onnx.checker.check_model(model)
    onnx.save(model, HERE / f"{name}.onnx")
    return model


def as_float_data(name, a):
    # float_data instead of raw_data: the other encoding a writer may choose.
    return helper.make_tensor(name, TensorProto.FLOAT, a.shape, a.flatten().tolist(), raw=False)


expected = {}

# PyTorch's classic export of Linear: Gemm with transB=1, weights as raw_data.
w1, b1, w2, b2 = w(4, 3), w(4), w(2, 4), w(2)
gemm = save(
    "gemm_elu",
    [
        helper.make_node("Gemm", ["obs", "w1", "b1"], ["h1"], name="fc1", transB=1),
        helper.make_node("Elu", ["h1"], ["a1"], name="act1", alpha=1.0),
        helper.make_node("Gemm", ["a1", "w2", "b2"], ["out"], name="fc2", transB=1, alpha=0.5, beta=2.0),
    ],
    [numpy_helper.from_array(a, n) for a, n in [(w1, "w1"), (b1, "b1"), (w2, "w2"), (b2, "b2")]],
    3,
    2,
)

# MatMul + Add with in x out weights as float_data, and one bias as a Constant node.
m1, c1, m2, c2, m3, c3 = w(3, 5), w(5), w(5, 4), w(4), w(4, 2), w(2)
matmul = save(
    "matmul_add",
    [
        helper.make_node("MatMul", ["obs", "m1"], ["x1"]),
        helper.make_node("Add", ["x1", "c1"], ["y1"]),
        helper.make_node("Elu", ["y1"], ["z1"]),
        helper.make_node("Constant", [], ["c2"], value=numpy_helper.from_array(c2, "c2")),
        helper.make_node("MatMul", ["z1", "m2"], ["x2"]),
        helper.make_node("Add", ["c2", "x2"], ["y2"]),
        helper.make_node("Elu", ["y2"], ["z2"]),
        helper.make_node("MatMul", ["z2", "m3"], ["x3"]),
        helper.make_node("Add", ["x3", "c3"], ["out"]),
    ],
    [as_float_data("m1", m1), as_float_data("c1", c1), as_float_data("m2", m2),
     as_float_data("m3", m3), as_float_data("c3", c3)],
    3,
    2,
)

# An operator the loader must refuse, naming the node.
save(
    "relu",
    [
        helper.make_node("Gemm", ["obs", "w1", "b1"], ["h1"], name="fc1", transB=1),
        helper.make_node("Relu", ["h1"], ["a1"], name="act1"),
        helper.make_node("Gemm", ["a1", "w2", "b2"], ["out"], name="fc2", transB=1),
    ],
    [numpy_helper.from_array(a, n) for a, n in [(w1, "w1"), (b1, "b1"), (w2, "w2"), (b2, "b2")]],
    3,
    2,
)

inputs = [[0.0, 0.0, 0.0], [1.0, -2.0, 0.5], [-1.5, 0.25, 3.0]]
for name, model in [("gemm_elu", gemm), ("matmul_add", matmul)]:
    ev = ReferenceEvaluator(model)
    outs = [ev.run(None, {"obs": np.array([x], dtype=np.float32)})[0][0].tolist() for x in inputs]
    expected[name] = {"inputs": inputs, "outputs": outs}

(HERE / "onnx_expected.json").write_text(json.dumps(expected, indent=1) + "\n")
print("wrote", sorted(p.name for p in HERE.glob("*.onnx")))
