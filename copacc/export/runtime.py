"""The fast path: an exported ProfilePredictor run by ONNX Runtime, one thread, no training stack.

:class:`OnnxProfilePredictor` loads the graph written by :func:`copacc.export.onnx_export.to_onnx`
(a ``.onnx`` file, its bytes or the ``ModelProto``) into one ``InferenceSession`` and predicts with
the ProfilePredictor signature, ``predict(X (M, F)) -> (M, L)`` in m/s². :meth:`predict_one` is the
single-context call of the ACC loop: one context (F,) -> one profile (L,), with the input checks
reduced to a shape test. It needs numpy and onnxruntime only (no scikit-learn, torch or copacc's
models), so it is what a vehicle-side process runs.

Examples
--------
>>> import numpy as np
>>> from copacc.export.onnx_export import to_onnx
>>> from copacc.zoo.end_to_end import MeanProfile
>>> m = MeanProfile().fit(np.zeros((4, 2)), np.arange(12.0).reshape(4, 3))
>>> fast = OnnxProfilePredictor(to_onnx(m))
>>> fast.n_features_in_, fast.L_, fast.predict_one(np.zeros(2)).tolist()
(2, 3, [4.5, 5.5, 6.5])
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import onnxruntime as ort

__all__ = ["OnnxProfilePredictor", "session"]


def session(model: Any, n_threads: int = 1) -> ort.InferenceSession:
    """An ONNX Runtime CPU session with ``n_threads`` intra-op threads (1: the ACC loop's budget), all
    graph optimisations on."""
    so = ort.SessionOptions()
    so.intra_op_num_threads = int(n_threads)
    so.inter_op_num_threads = 1
    so.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
    so.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
    so.log_severity_level = 3
    if hasattr(model, "SerializeToString"):
        model = model.SerializeToString()
    elif isinstance(model, str | Path):
        model = str(model)
    return ort.InferenceSession(model, so, providers=["CPUExecutionProvider"])


class OnnxProfilePredictor:
    """An exported ProfilePredictor (see module docstring).

    Parameters
    ----------
    model : str, Path, bytes or onnx.ModelProto
        The exported graph.
    n_threads : int, default=1
        ONNX Runtime intra-op threads.

    Attributes
    ----------
    n_features_in_ : int
        Context features F.
    L_ : int
        Profile points L.
    model_name : str
        The exported ProfilePredictor's class.
    """

    def __init__(self, model: Any, n_threads: int = 1) -> None:
        self.session_ = session(model, n_threads)
        meta = self.session_.get_modelmeta().custom_metadata_map
        self.n_features_in_ = int(meta["copacc.n_features"])
        self.L_ = int(meta["copacc.L"])
        self.model_name = meta.get("copacc.model", "")
        self._input = self.session_.get_inputs()[0].name
        self._output = [self.session_.get_outputs()[0].name]
        # predict_one's buffers, bound once: no input conversion or output allocation per call
        self._x1 = np.zeros((1, self.n_features_in_))                           # (1, F)
        self._y1 = np.zeros((1, self.L_))                                       # (1, L)
        self._binding = self.session_.io_binding()
        self._binding.bind_ortvalue_input(self._input, ort.OrtValue.ortvalue_from_numpy(self._x1))
        self._binding.bind_ortvalue_output(self._output[0], ort.OrtValue.ortvalue_from_numpy(self._y1))

    def predict(self, X: Any) -> np.ndarray:
        """Profiles (M, L) float64 for contexts (M, F)."""
        X = np.ascontiguousarray(X, dtype=np.float64)
        if X.ndim != 2 or X.shape[1] != self.n_features_in_:
            raise ValueError(f"contexts must be (M, {self.n_features_in_}), got shape {X.shape}")
        if not np.isfinite(X).all():
            raise ValueError("contexts contain NaN/inf")
        return self.session_.run(self._output, {self._input: X})[0]

    def predict_one(self, x: np.ndarray) -> np.ndarray:
        """One profile (L,) for one context (F,) float64 — the single-context call of the ACC loop.

        The context is copied into a buffer bound to the session once (ONNX Runtime's I/O binding),
        so a call converts and allocates nothing but the returned copy. One instance per thread.
        """
        if x.shape != (self.n_features_in_,):
            raise ValueError(f"a context must be ({self.n_features_in_},), got shape {x.shape}")
        self._x1[0] = x
        self.session_.run_with_iobinding(self._binding)
        return self._y1[0].copy()
