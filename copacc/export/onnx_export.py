"""Fitted ProfilePredictors as one ONNX graph each: contexts (N, F) float64 -> profiles (N, L) float64.

:func:`to_onnx` converts

* the **hybrid** (:class:`~copacc.zoo.pipeline.HybridProfilePredictor`, ``prediction="hard"``): the
  classifier (skl2onnx: random forest, extra trees, decision tree, gradient boosting, the scaled
  logistic regression and kNN) gives the cluster label; the centroid of that label is gathered;
  the residual decoder (the 1D-CNN through ``torch.onnx``, or the centroid-only, ridge and MLP
  decoders) adds its residual;
* the **end-to-end** models: mean, ridge, MLP (``torch.onnx``), GPR (the posterior mean written out:
  standardise, ARD-RBF kernel against the training contexts, ``K @ alpha``, inverse PCA) and GMR (the
  responsibilities as a softmax of Gaussian log densities, the local linear regressions, inverse PCA).

Every other model or stage raises :class:`NotExportable` naming the part and why (the XGBoost and
window-reading MiniRocket classifiers, the kNN and GP residual decoders, the kNN regressor, the
hybrid's ``prediction="soft"``). :func:`exportable` asks without raising.

Precision: the graph's input and output are float64; the tree classifiers run on the float32
contexts (scikit-learn's trees cast to float32 too), the CNN in float32 (as it was trained);
everything else in float64. :func:`copacc.run.export.export_run` checks every exported graph against
the Python model on every event of the run's EventSet and records the largest difference.

Examples
--------
>>> import numpy as np
>>> from copacc.export.runtime import OnnxProfilePredictor
>>> from copacc.zoo.end_to_end import RidgeProfile
>>> rng = np.random.default_rng(0)
>>> X, A = rng.normal(size=(30, 3)), rng.normal(size=(30, 5))
>>> m = RidgeProfile().fit(X, A)
>>> fast = OnnxProfilePredictor(to_onnx(m))
>>> bool(np.abs(fast.predict(X) - m.predict(X)).max() < 1e-12)
True
"""

from __future__ import annotations

import io
import logging
import warnings
from typing import Any

import numpy as np
import onnx
from onnx import TensorProto

from copacc.export.graph import ML_OPSET, OPSET, Graph

__all__ = ["to_onnx", "exportable", "NotExportable", "INPUT", "OUTPUT"]

_log = logging.getLogger(__name__)

#: names of the exported graph's input (contexts, (N, F) float64) and output (profiles, (N, L) float64)
INPUT, OUTPUT = "contexts", "profiles"


class NotExportable(ValueError):
    """The model (or one of its stages) has no ONNX export; the message names the part and why."""


# --------------------------------------------------------------------------------------------------
# shared pieces
# --------------------------------------------------------------------------------------------------

def _standardise(g: Graph, x: str, scaler: Any) -> str:
    """StandardScaler.transform: (x - mean_) / scale_  (N, F)."""
    mean = np.zeros(scaler.n_features_in_) if scaler.mean_ is None else scaler.mean_
    scale = np.ones(scaler.n_features_in_) if scaler.scale_ is None else scaler.scale_
    return g.node("Div", [g.node("Sub", [x, g.const(mean)]), g.const(scale)])


def _affine(g: Graph, z: str, coef: np.ndarray, intercept: Any) -> str:
    """z (N, D) @ coef.T (D, L) + intercept (L,)."""
    coef = np.atleast_2d(np.asarray(coef, float))             # (L, D)
    return g.node("Add", [g.node("MatMul", [z, g.const(coef.T)]), g.const(np.atleast_1d(intercept))])


def _inverse_pca(g: Graph, z_std: str, score_scaler: Any, pca: Any) -> str:
    """Standardised PCA scores (N, P) -> profiles (N, L): inverse score scaling, then the inverse PCA."""
    if getattr(pca, "whiten", False):
        raise NotExportable("a whitened PCA is not exported")
    z = g.node("Add", [g.node("Mul", [z_std, g.const(score_scaler.scale_)]), g.const(score_scaler.mean_)])
    return _affine(g, z, pca.components_.T, pca.mean_)


def _zeros_like_rows(g: Graph, x: str, n_features: int, width: int) -> str:
    """A (N, width) zero matrix with the batch size of x (N, F)."""
    return g.node("MatMul", [x, g.const(np.zeros((n_features, width)))])


def _torch_part(g: Graph, module: Any, examples: tuple[Any, ...], inputs: list[str], prefix: str) -> str:
    """Embed a torch module (eval mode, legacy TorchScript exporter, :data:`OPSET`); returns its output."""
    import torch

    names = [f"in{i}" for i in range(len(examples))]
    buf = io.BytesIO()
    was_training = module.training
    module.eval()
    try:
        with warnings.catch_warnings(), torch.no_grad():
            warnings.simplefilter("ignore")                   # the TorchScript exporter's deprecation notice
            torch.onnx.export(module, examples, buf, dynamo=False, opset_version=OPSET, input_names=names,
                              output_names=["out"], dynamic_axes={n: {0: "N"} for n in [*names, "out"]})
    finally:
        module.train(was_training)
    return g.embed(onnx.load_from_string(buf.getvalue()), inputs, prefix)[0]


# --------------------------------------------------------------------------------------------------
# hybrid stages
# --------------------------------------------------------------------------------------------------

def _classifier_label(g: Graph, x: str, clf: Any, n_features: int, n_clusters: int) -> str:
    """The classifier's label (N,) int64, the classifier run by skl2onnx on float32 contexts."""
    from skl2onnx import to_onnx as skl_to_onnx
    from skl2onnx.common.data_types import DoubleTensorType, FloatTensorType

    from copacc.zoo.classifiers import ScaledKNeighborsClassifier, _ScaledClassifier
    from copacc.zoo.tags import class_tags

    name = type(clf).__name__
    if class_tags(clf).get("input") == "windows":
        raise NotExportable(f"classifier {name} reads the context windows (N, C, T); only classifiers of the "
                            f"context features are exported")
    classes = np.asarray(clf.classes_)
    if isinstance(clf, ScaledKNeighborsClassifier):
        # written out: skl2onnx 1.20's distance-weighted kNN vote disagrees with scikit-learn's
        return _knn_label(g, x, clf, classes)
    est = clf.pipeline_ if isinstance(clf, _ScaledClassifier) else clf
    final = est.steps[-1][1] if hasattr(est, "steps") else est
    if classes.dtype.kind not in "iu" or classes.min() < 0 or classes.max() >= n_clusters:
        raise NotExportable(f"classifier {name}: classes {classes.tolist()} are not cluster ids 0..{n_clusters - 1}")
    opts: dict[str, Any] = {"zipmap": False}
    # trees compare float32 values (as scikit-learn's do); the rest runs in float64 like the Python model
    trees = hasattr(final, "estimators_") or hasattr(final, "tree_")
    in_type = FloatTensorType if trees else DoubleTensorType
    try:
        m = skl_to_onnx(est, initial_types=[("x", in_type([None, n_features]))],
                        options={id(final): opts}, target_opset={"": OPSET, "ai.onnx.ml": ML_OPSET})
    except Exception as e:                                    # no converter registered, or the converter fails
        raise NotExportable(f"classifier {name}: skl2onnx could not convert it here "
                            f"({type(e).__name__}: {str(e).splitlines()[0][:200]})") from e
    label = g.embed(m, [g.node("Cast", [x], to=TensorProto.FLOAT) if trees else x], "classifier")[0]
    return g.node("Cast", [label], to=TensorProto.INT64)      # (N,)


def _knn_label(g: Graph, x: str, clf: Any, classes: np.ndarray) -> str:
    """The k-nearest-neighbour vote in float64: TopK of the squared distances to the standardised training
    contexts, weights 1 (uniform) or 1 / distance (an exact match takes all the weight), ArgMax of the votes."""
    knn = clf.pipeline_[-1]
    if knn.effective_metric_ != "euclidean" or knn.weights not in ("uniform", "distance"):
        raise NotExportable(f"classifier {type(clf).__name__}: metric {knn.effective_metric_!r} / weights "
                            f"{knn.weights!r} are not exported (euclidean, uniform or distance)")
    Xt, k = clf.fit_X_, int(min(knn.n_neighbors, len(clf.fit_X_)))
    onehot = (clf.fit_y_[:, None] == classes[None, :]).astype(np.float64)          # (T, K)
    xs = _standardise(g, x, clf.pipeline_[0])                                        # (N, F)
    d2 = g.node("Sub", [g.node("Add", [g.node("ReduceSum", [g.node("Mul", [xs, xs]), g.const([1])], keepdims=1),
                                        g.const((Xt * Xt).sum(axis=1)[None, :])]),
                        g.node("Mul", [g.node("MatMul", [xs, g.const(Xt.T)]), g.const(2.0)])])
    d2 = g.node("Max", [d2, g.const(0.0)])                                           # (N, T)
    d_k, idx = g.node("TopK", [d2, g.const([k])], n_out=2, axis=1, largest=0, sorted=1)   # (N, k)
    if knn.weights == "uniform":
        w = g.node("Add", [g.node("Mul", [d_k, g.const(0.0)]), g.const(1.0)])
    else:
        d = g.node("Sqrt", [d_k])
        exact = g.node("Cast", [g.node("Equal", [d, g.const(0.0)])], to=TensorProto.DOUBLE)    # (N, k)
        any_exact = g.node("ReduceMax", [exact], axes=[1], keepdims=1)                        # (N, 1) (opset 17: axes attribute)
        inv = g.node("Div", [g.const(1.0), g.node("Max", [d, g.const(1e-300)])])
        w = g.node("Add", [g.node("Mul", [exact, any_exact]),
                           g.node("Mul", [inv, g.node("Sub", [g.const(1.0), any_exact])])])
    votes = g.node("Gather", [g.const(onehot), idx], axis=0)                         # (N, k, K)
    score = g.node("ReduceSum", [g.node("Mul", [votes, g.node("Unsqueeze", [w, g.const([2])])]), g.const([1])],
                   keepdims=0)                                                        # (N, K)
    best = g.node("ArgMax", [score], axis=1, keepdims=0)                              # (N,)
    return g.node("Gather", [g.const(classes.astype(np.int64)), best], axis=0)


def _one_hot(g: Graph, label: str, classes: np.ndarray) -> str:
    """(N, K) float64 indicator of label among classes."""
    eq = g.node("Equal", [g.node("Unsqueeze", [label, g.const([1])]), g.const(np.asarray(classes, np.int64)[None, :])])
    return g.node("Cast", [eq], to=TensorProto.DOUBLE)


def _decoder_residual(g: Graph, x: str, label: str, dec: Any, n_clusters: int,
                      offset: list[np.ndarray] | None = None) -> str:
    """The decoder's residual (N, L) float64 for contexts x (N, F) and cluster labels (N,).

    With ``offset`` (a list), a constant (L,) part of the residual may be left out of the graph and
    appended to it instead, for the caller to fold into its centroids.
    """
    from copacc.zoo.cnn_decoder import Cnn1dDecoder
    from copacc.zoo.decoders import CentroidDecoder, MlpDecoder, RidgeDecoder

    F, L = dec.n_features_in_, dec.L_
    if isinstance(dec, CentroidDecoder):
        return _zeros_like_rows(g, x, F, L)
    classes = np.asarray(dec.classes_, np.int64)
    if isinstance(dec, RidgeDecoder | MlpDecoder):
        design = g.node("Concat", [_standardise(g, x, dec.scaler_), _one_hot(g, label, classes)], axis=1)
        if isinstance(dec, RidgeDecoder):
            return _affine(g, design, dec.ridge_.coef_, dec.ridge_.intercept_)
        from skl2onnx import to_onnx as skl_to_onnx
        from skl2onnx.common.data_types import DoubleTensorType
        m = skl_to_onnx(dec.mlp_, initial_types=[("x", DoubleTensorType([None, F + len(classes)]))],
                        target_opset={"": OPSET, "ai.onnx.ml": ML_OPSET})
        z = g.node("Reshape", [g.embed(m, [design], "decoder")[0], g.const([-1, L])])
        return g.node("Add", [g.node("Mul", [z, g.const(dec.r_scale_)]), g.const(dec.r_mean_)])
    if isinstance(dec, Cnn1dDecoder):
        missing = sorted(set(range(n_clusters)) - set(classes.tolist()))
        if missing:
            raise NotExportable(f"decoder Cnn1dDecoder never saw cluster(s) {missing}")
        idx = label if np.array_equal(classes, np.arange(n_clusters)) else \
            g.node("Gather", [g.const(np.searchsorted(classes, np.arange(n_clusters))), label], axis=0)   # (N,)
        r = g.node("Cast", [_cnn1d(g, g.node("Cast", [x], to=TensorProto.FLOAT), idx, dec)], to=TensorProto.DOUBLE)
        if offset is None:
            return g.node("Add", [r, g.const(dec.r_mean_)])
        offset.append(np.asarray(dec.r_mean_, float))
        return r
    raise NotExportable(f"decoder {type(dec).__name__} has no ONNX export (exported: CentroidDecoder, "
                        f"RidgeDecoder, MlpDecoder, Cnn1dDecoder)")


def _cnn1d(g: Graph, x32: str, idx: str, dec: Any) -> str:
    """The 1D-CNN decoder written out in float32 from its weights, with its affine maps folded in.

    The module (:class:`copacc.zoo.cnn_decoder._Cnn1dNet`) computes ``fc(concat(E[idx], (x - μ) / σ))``
    then the transposed convolutions, and the decoder rescales by ``r_scale``. Folded here: the
    standardisation into the first layer's context weights, the embedding into a (K, H) table added
    to that layer's bias, ``r_scale`` into the last convolution. Returns the residual minus ``r_mean``
    (N, L) float32 (the caller adds ``r_mean``): one Gather, two Gemm, the convolutions, no Concat,
    Sub, Div or Mul.
    """
    import torch

    net = dec.module_
    with torch.no_grad():
        E = net.embedding.weight.double().numpy()                                  # (K, Ed)
        lin0, lin1 = net.fc[0], net.fc[2]
        W0, b0 = lin0.weight.double().numpy(), lin0.bias.double().numpy()          # (H, Ed + F), (H,)
        W1, b1 = lin1.weight.double().numpy(), lin1.bias.double().numpy()          # (C0 L0, H)
    Ed = E.shape[1]
    mu, sd = dec.scaler_.mean_, dec.scaler_.scale_
    Wx = W0[:, Ed:] / sd                                                           # (H, F) on raw contexts
    table = E @ W0[:, :Ed].T + b0 - W0[:, Ed:] @ (mu / sd)                         # (K, H): embedding + bias
    f32 = np.float32
    h = g.node("Gemm", [x32, g.const(Wx.T, f32), g.node("Gather", [g.const(table, f32), idx], axis=0)])
    h = g.node("Gemm", [g.node("Relu", [h]), g.const(W1.T, f32), g.const(b1, f32)])           # (N, C0 L0)
    h = g.node("Reshape", [h, g.const([-1, net.c0, net.L0])])                                  # (N, C0, L0)
    convs = [m for m in net.deconv if isinstance(m, torch.nn.ConvTranspose1d)]
    for m in net.deconv:
        if isinstance(m, torch.nn.ReLU):
            h = g.node("Relu", [h])
            continue
        w, b = m.weight.detach().double().numpy(), m.bias.detach().double().numpy()           # (Cin, Cout, k)
        if m is convs[-1]:
            w, b = w * dec.r_scale_, b * dec.r_scale_
        h = g.node("ConvTranspose", [h, g.const(w, f32), g.const(b, f32)], kernel_shape=[m.kernel_size[0]],
                   strides=[m.stride[0]], pads=[m.padding[0], m.padding[0]], output_padding=[m.output_padding[0]])
    out = g.node("Reshape", [h, g.const([-1, net.L0 * 2 ** len(convs)])])                     # (N, L0 2^S)
    if net.L0 * 2 ** len(convs) != net.L:
        out = g.node("Slice", [out, g.const([0]), g.const([net.L]), g.const([1])])
    return out


def _hybrid(g: Graph, x: str, model: Any) -> str:
    if model.prediction != "hard":
        raise NotExportable(f"the hybrid with prediction={model.prediction!r} is not exported (only 'hard', "
                            f"the paper's)")
    F = model.n_features_in_
    label = _classifier_label(g, x, model.classifier_, F, model.k_)
    offset: list[np.ndarray] = []
    residual = _decoder_residual(g, x, label, model.decoder_, model.k_, offset)
    centroids = model.centroids_ + sum(offset, np.zeros(model.centroids_.shape[1]))    # (K, L), decoder's mean folded in
    return g.node("Add", [g.node("Gather", [g.const(centroids), label], axis=0), residual])


# --------------------------------------------------------------------------------------------------
# end-to-end models
# --------------------------------------------------------------------------------------------------

def _gpr(g: Graph, x: str, model: Any) -> str:
    """Posterior means of the per-component GPs: c * exp(-|x/l - X/l|^2 / 2) @ alpha, then inverse PCA."""
    from sklearn.gaussian_process.kernels import RBF, ConstantKernel, Product, Sum, WhiteKernel

    xs = _standardise(g, x, model.scaler_)
    cols = []
    for j, gp in enumerate(model.gprs_):
        k = gp.kernel_
        ok = (isinstance(k, Sum) and isinstance(k.k1, Product) and isinstance(k.k1.k1, ConstantKernel)
              and isinstance(k.k1.k2, RBF) and isinstance(k.k2, WhiteKernel) and not gp.normalize_y)
        if not ok:
            raise NotExportable(f"GPR component {j}: kernel {k} is not the exported C * RBF + White")
        ls = np.broadcast_to(np.asarray(k.k1.k2.length_scale, float), (model.n_features_in_,))
        Xt = gp.X_train_ / ls                                               # (T, F)
        u = g.node("Div", [xs, g.const(ls)])                                # (N, F)
        uu = g.node("ReduceSum", [g.node("Mul", [u, u]), g.const([1])], keepdims=1)       # (N, 1)
        cross = g.node("MatMul", [u, g.const(Xt.T)])                        # (N, T)
        d2 = g.node("Sub", [g.node("Add", [uu, g.const((Xt * Xt).sum(axis=1)[None, :])]),
                            g.node("Mul", [cross, g.const(2.0)])])
        d2 = g.node("Max", [d2, g.const(0.0)])                              # rounding below 0
        kx = g.node("Exp", [g.node("Mul", [d2, g.const(-0.5)])])            # (N, T)
        alpha = np.asarray(gp.alpha_, float).reshape(-1, 1) * float(k.k1.k1.constant_value)
        cols.append(g.node("MatMul", [kx, g.const(alpha)]))                 # (N, 1)
    z = cols[0] if len(cols) == 1 else g.node("Concat", cols, axis=1)       # (N, P)
    return _inverse_pca(g, z, model.score_scaler_, model.pca_)


def _gmr(g: Graph, x: str, model: Any) -> str:
    """E[z | x]: softmax of the components' log densities times their conditional means, inverse PCA."""
    xs = _standardise(g, x, model.scaler_)
    K = len(model.mu_x_)
    logps, conds = [], []
    for k in range(K):
        d = g.node("Sub", [xs, g.const(model.mu_x_[k])])                     # (N, F)
        u = g.node("MatMul", [d, g.const(np.linalg.inv(model.chol_xx_[k]).T)])  # L⁻¹ d  as rows
        m2 = g.node("ReduceSum", [g.node("Mul", [u, u]), g.const([1])], keepdims=1)   # (N, 1)
        logps.append(g.node("Add", [g.node("Mul", [m2, g.const(-0.5)]), g.const([model.log_norm_[k]])]))
        conds.append(_affine(g, d, model.coef_[k], model.mu_a_[k]))          # (N, P)
    w = g.node("Softmax", [g.node("Concat", logps, axis=1) if K > 1 else logps[0]], axis=1)   # (N, K)
    terms = [g.node("Mul", [g.node("MatMul", [w, g.const(np.eye(K)[:, [k]])]), conds[k]]) for k in range(K)]
    z = terms[0] if K == 1 else g.node("Sum", terms)
    return _inverse_pca(g, z, model.score_scaler_, model.pca_)


def _end_to_end(g: Graph, x: str, model: Any) -> str:
    import torch

    from copacc.zoo.end_to_end import MeanProfile, RidgeProfile
    from copacc.zoo.mlp_profile import MlpProfile
    from copacc.zoo.probabilistic import GmrProfile, GprProfile

    if isinstance(model, MeanProfile):
        return g.node("Add", [_zeros_like_rows(g, x, model.n_features_in_, model.L_), g.const(model.mean_)])
    if isinstance(model, RidgeProfile):
        return _affine(g, _standardise(g, x, model.scaler_), model.ridge_.coef_, model.ridge_.intercept_)
    if isinstance(model, MlpProfile):
        ex = (torch.zeros(2, model.n_features_in_, dtype=torch.float64),)
        out = _torch_part(g, model.module_, ex, [_standardise(g, x, model.scaler_)], "mlp")
        return g.node("Add", [g.node("Mul", [out, g.const(model.a_scale_)]), g.const(model.a_mean_)])
    if isinstance(model, GprProfile):
        return _gpr(g, x, model)
    if isinstance(model, GmrProfile):
        return _gmr(g, x, model)
    raise NotExportable(f"{type(model).__name__} has no ONNX export (exported: the hybrid, MeanProfile, "
                        f"RidgeProfile, MlpProfile, GprProfile, GmrProfile)")


def to_onnx(model: Any) -> onnx.ModelProto:
    """The fitted ``model`` as one ONNX graph ``contexts (N, F) float64 -> profiles (N, L) float64``.

    Raises :class:`NotExportable` (naming the part) for what has no export.
    """
    from sklearn.utils.validation import check_is_fitted

    from copacc.zoo.pipeline import HybridProfilePredictor

    check_is_fitted(model, "L_")
    if getattr(model, "_target_1d", False):
        raise NotExportable(f"{type(model).__name__} was fitted on a 1-D target; export needs profiles (N, L)")
    g = Graph()
    x = g.input(INPUT, np.float64, model.n_features_in_)
    out = _hybrid(g, x, model) if isinstance(model, HybridProfilePredictor) else _end_to_end(g, x, model)
    m = g.model([out], [OUTPUT], doc=f"copacc {type(model).__name__}: contexts (N, {model.n_features_in_}) "
                                     f"float64 -> profiles (N, {model.L_}) float64, m/s^2")
    onnx.helper.set_model_props(m, {"copacc.model": type(model).__name__, "copacc.n_features": str(model.n_features_in_),
                                    "copacc.L": str(model.L_)})
    return m


def exportable(model: Any) -> tuple[bool, str]:
    """``(True, "")``, or ``(False, reason)`` if :func:`to_onnx` would raise :class:`NotExportable`."""
    try:
        to_onnx(model)
    except NotExportable as e:
        return False, str(e)
    return True, ""
