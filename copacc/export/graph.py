"""A small ONNX graph builder: constants, nodes, and whole converted models embedded as subgraphs.

copacc's exported predictors are *one* ONNX graph each (one ``InferenceSession.run`` per call: the
per-call overhead of ONNX Runtime is paid once). The parts come from three places — skl2onnx for the
scikit-learn classifiers, ``torch.onnx`` for the CNN and the MLP, and hand-written nodes for the
linear algebra (scalers, PCA, centroids, Gaussian-process means) — and :class:`Graph` puts them
together: :meth:`Graph.embed` copies a converted model's nodes and weights under a name prefix and
wires its inputs to values of the outer graph.

Examples
--------
>>> import numpy as np, onnxruntime as ort
>>> g = Graph()
>>> x = g.input("x", np.float64, 2)
>>> y = g.node("Add", [g.node("MatMul", [x, g.const(np.eye(2) * 2.0)]), g.const(np.ones(2))])
>>> m = g.model([y], ["y"])
>>> s = ort.InferenceSession(m.SerializeToString(), providers=["CPUExecutionProvider"])
>>> s.run(None, {"x": np.array([[1.0, 2.0]])})[0].tolist()
[[3.0, 5.0]]
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import onnx
from onnx import TensorProto, helper, numpy_helper

__all__ = ["Graph", "OPSET", "ML_OPSET"]

#: the default-domain opset of every exported graph (skl2onnx and torch.onnx are asked for the same)
OPSET = 17
#: the ``ai.onnx.ml`` opset (tree ensembles, scalers, linear classifiers from skl2onnx)
ML_OPSET = 3

_DTYPES = {np.dtype(np.float64): TensorProto.DOUBLE, np.dtype(np.float32): TensorProto.FLOAT,
           np.dtype(np.int64): TensorProto.INT64}


class Graph:
    """Accumulates the nodes, initialisers and inputs of one ONNX graph (see module docstring)."""

    def __init__(self) -> None:
        self.nodes: list[onnx.NodeProto] = []
        self.initializers: list[onnx.TensorProto] = []
        self.inputs: list[onnx.ValueInfoProto] = []
        self.opsets: dict[str, int] = {"": OPSET}
        self._n = 0

    def _name(self, stem: str) -> str:
        self._n += 1
        return f"{stem}_{self._n}"

    def input(self, name: str, dtype: Any, width: int) -> str:
        """A graph input of shape (N, width), N dynamic."""
        self.inputs.append(helper.make_tensor_value_info(name, _DTYPES[np.dtype(dtype)], ["N", int(width)]))
        return name

    def const(self, value: Any, dtype: Any = None) -> str:
        """An initialiser holding ``value`` (float64 unless ``dtype`` or an integer array says otherwise)."""
        arr = np.asarray(value)
        if dtype is not None:
            arr = arr.astype(dtype)
        elif arr.dtype.kind in "iu":
            arr = arr.astype(np.int64)
        else:
            arr = arr.astype(np.float64)
        name = self._name("const")
        self.initializers.append(numpy_helper.from_array(np.ascontiguousarray(arr), name))
        return name

    def node(self, op: str, inputs: Sequence[str], n_out: int = 1, domain: str = "",
             **attrs: Any) -> str | list[str]:
        """Append a node; returns its output name (a list when ``n_out > 1``)."""
        outs = [self._name(op.lower()) for _ in range(n_out)]
        self.nodes.append(helper.make_node(op, list(inputs), outs, name=self._name(f"n_{op}"), domain=domain,
                                           **attrs))
        return outs[0] if n_out == 1 else outs

    def embed(self, model: onnx.ModelProto, inputs: Sequence[str], prefix: str) -> list[str]:
        """Copy ``model``'s graph in, its inputs fed by ``inputs`` (outer names); returns its outputs' names.

        Every inner value is renamed ``<prefix>/<name>``; opset imports are merged (the newest
        version of each domain; :data:`OPSET` is asked of every converter so that they agree).
        """
        graph = model.graph
        init_names = {t.name for t in graph.initializer}
        graph_inputs = [i.name for i in graph.input if i.name not in init_names]
        if len(graph_inputs) != len(inputs):
            raise ValueError(f"{prefix}: the model has inputs {graph_inputs}, {len(inputs)} given")
        rename = dict(zip(graph_inputs, inputs))

        def new(name: str) -> str:
            if not name:
                return name                                   # an omitted optional input
            return rename.setdefault(name, f"{prefix}/{name}")

        for t in graph.initializer:
            t2 = onnx.TensorProto()
            t2.CopyFrom(t)
            t2.name = new(t.name)
            self.initializers.append(t2)
        for n in graph.node:
            if any(a.type in (onnx.AttributeProto.GRAPH, onnx.AttributeProto.GRAPHS) for a in n.attribute):
                raise ValueError(f"{prefix}: node {n.name} ({n.op_type}) has a subgraph; not supported")
            n2 = onnx.NodeProto()
            n2.CopyFrom(n)
            del n2.input[:]
            del n2.output[:]
            n2.input.extend(new(i) for i in n.input)
            n2.output.extend(new(o) for o in n.output)
            n2.name = f"{prefix}/{n.name or self._name('node')}"
            self.nodes.append(n2)
        for op in model.opset_import:
            self.opsets[op.domain] = max(self.opsets.get(op.domain, 0), op.version)
        return [new(o.name) for o in graph.output]

    def model(self, outputs: Sequence[str], names: Sequence[str], doc: str = "") -> onnx.ModelProto:
        """The finished, checked model; ``outputs`` are renamed ``names`` (float64, shape (N, L) each)."""
        nodes = list(self.nodes)
        out_info = []
        for src, name in zip(outputs, names):
            nodes.append(helper.make_node("Identity", [src], [name], name=f"out_{name}"))
            out_info.append(helper.make_tensor_value_info(name, TensorProto.DOUBLE, ["N", None]))
        g = helper.make_graph(nodes, "copacc", self.inputs, out_info, self.initializer_list())
        m = helper.make_model(g, opset_imports=[helper.make_opsetid(d, v) for d, v in sorted(self.opsets.items())],
                              producer_name="copacc", doc_string=doc)
        m.ir_version = min(m.ir_version, 10)                  # what onnxruntime 1.18+ reads
        onnx.checker.check_model(m)
        return m

    def initializer_list(self) -> list[onnx.TensorProto]:
        """The initialisers, each name once."""
        seen: dict[str, onnx.TensorProto] = {}
        for t in self.initializers:
            seen.setdefault(t.name, t)
        return list(seen.values())
