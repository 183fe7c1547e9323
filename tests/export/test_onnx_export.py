"""Every zoo member is either exported to one ONNX graph that reproduces the Python model on held-out
contexts, or refuses with a reason that names it — listed here, so that a lost export fails a test."""

from __future__ import annotations

import numpy as np
import onnx
import pytest
from sklearn.ensemble import RandomForestClassifier

from copacc.export.graph import OPSET, Graph
from copacc.export.onnx_export import NotExportable, exportable, to_onnx
from copacc.export.runtime import OnnxProfilePredictor
from copacc.zoo.clustering import AgglomerativeClusterer
from copacc.zoo.decoders import CentroidDecoder
from copacc.zoo.k_selection import FixedK
from copacc.zoo.pipeline import HybridProfilePredictor
from copacc.zoo.registry import components

#: zoo members with no export: the classes tagged ``onnx: False`` (copacc.zoo.tags), each refused with
#: an error that names it. A new component is there until the exporter learns it: adding one takes its
#: class and its config file, nothing here.
NOT_EXPORTED = {c.id: c.cls.__name__ for c in components() if c.tags.get("onnx") is False}
#: largest |ONNX - Python| accepted (m/s²): float32 trees and CNN, float64 elsewhere
TOL = 1e-5


def _data(n: int = 72, L: int = 40, seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Contexts (n, 11) whose first feature picks one of three profile shapes, + a held-out (30, 11)."""
    rng = np.random.default_rng(seed)
    X = rng.normal(size=(n, 11))
    tau = np.linspace(0, 1, L)
    k = np.digitize(X[:, 0], [-0.4, 0.4])                               # three families
    shapes = np.stack([np.sin(np.pi * tau), 2 * np.sin(np.pi * tau) ** 2, 0.5 * tau])
    A = shapes[k] * (1 + 0.2 * X[:, 1:2]) + 0.02 * rng.normal(size=(n, L))
    return X, A, rng.normal(size=(30, 11))


def _check(model, X_new: np.ndarray, tol: float = TOL) -> float:
    fast = OnnxProfilePredictor(to_onnx(model))
    diff = float(np.abs(fast.predict(X_new) - model.predict(X_new)).max())
    assert diff <= tol, diff
    # one context, the loop's call: the same profile
    np.testing.assert_allclose(fast.predict_one(X_new[0]), model.predict(X_new[:1])[0], atol=tol)
    return diff


def _hybrid(classifier=None, decoder=None) -> HybridProfilePredictor:
    return HybridProfilePredictor(AgglomerativeClusterer(), FixedK(3),
                                  RandomForestClassifier(20, random_state=0) if classifier is None else classifier,
                                  CentroidDecoder() if decoder is None else decoder)


def test_the_paper_pipeline_is_exported_and_the_known_refusals_are_tagged() -> None:
    """What a vehicle needs is exported; the refusals known today are tagged as such (the tag, not a
    list here, decides: a component added later needs no line in this file)."""
    assert not {"predictor/hybrid", "classifier/random_forest", "decoder/cnn1d"} & set(NOT_EXPORTED)
    assert {"predictor/knn", "classifier/xgboost", "classifier/hist_gradient_boosting", "classifier/minirocket",
            "decoder/knn", "decoder/gpr"} <= set(NOT_EXPORTED)


@pytest.mark.parametrize("comp", components("predictor"), ids=lambda c: c.id)
def test_every_predictor_is_exported_or_says_why(comp) -> None:
    X, A, X_new = _data()
    model = (_hybrid() if comp.name == "hybrid" else comp.build()).fit(X, A)
    if comp.id in NOT_EXPORTED:
        with pytest.raises(NotExportable, match=NOT_EXPORTED[comp.id]) as err:
            to_onnx(model)
        # the check the export task and the leaderboard use says the same: not exportable, and why
        ok, why = exportable(model)
        assert ok is False and NOT_EXPORTED[comp.id] in why and why == str(err.value)
        return
    assert exportable(model) == (True, "")
    _check(model, X_new, tol=1e-9 if comp.name != "hybrid" else TOL)


@pytest.mark.parametrize("comp", [pytest.param(c, marks=pytest.mark.slow) if c.tags["cost"] == "slow" else c
                                  for c in components("classifier")], ids=lambda c: c.id)   # MiniRocket: numba, slow
def test_every_classifier_of_the_hybrid(comp) -> None:
    X, A, X_new = _data()
    clf = comp.build()
    kw = {}
    if comp.tags.get("input") == "windows":
        kw["windows"] = np.random.default_rng(1).normal(size=(len(X), 2, 32))
    model = _hybrid(classifier=clf).fit(X, A, **kw)
    if comp.id in NOT_EXPORTED:
        with pytest.raises(NotExportable, match=NOT_EXPORTED[comp.id]):
            to_onnx(model)
        return
    _check(model, X_new)
    # the label is the classifier's on every held-out context (a flipped tree decision would show here)
    assert len(np.unique(model.predict_labels(X_new))) >= 2


@pytest.mark.parametrize("comp", components("decoder"), ids=lambda c: c.id)
def test_every_decoder_of_the_hybrid(comp) -> None:
    X, A, X_new = _data()
    model = _hybrid(decoder=comp.build()).fit(X, A)
    if comp.id in NOT_EXPORTED:
        with pytest.raises(NotExportable, match=NOT_EXPORTED[comp.id]):
            to_onnx(model)
        return
    _check(model, X_new)
    # the decoder's residual is in the graph: it is not the centroid-only prediction
    if comp.name != "none":
        assert np.abs(model.predict(X_new) - model.predict_centroid(X_new)).max() > 1e-3


def test_soft_prediction_and_1d_targets_are_refused() -> None:
    X, A, _ = _data()
    with pytest.raises(NotExportable, match="prediction='soft'"):
        to_onnx(_hybrid().set_params(prediction="soft").fit(X, A))
    from copacc.zoo.end_to_end import RidgeProfile
    with pytest.raises(NotExportable, match="1-D target"):
        to_onnx(RidgeProfile().fit(X, A[:, 0]))


def test_the_graph_is_one_checked_model_with_metadata() -> None:
    from copacc.zoo.probabilistic import GmrProfile
    X, A, _ = _data()
    m = to_onnx(GmrProfile(n_components=2, random_state=0).fit(X, A))
    onnx.checker.check_model(m)
    assert {o.domain: o.version for o in m.opset_import}[""] == OPSET
    meta = {p.key: p.value for p in m.metadata_props}
    assert meta == {"copacc.model": "GmrProfile", "copacc.n_features": "11", "copacc.L": "40"}
    assert [i.name for i in m.graph.input] == ["contexts"] and [o.name for o in m.graph.output] == ["profiles"]


def test_the_runtime_refuses_wrong_shapes_and_nan() -> None:
    from copacc.zoo.end_to_end import MeanProfile
    fast = OnnxProfilePredictor(to_onnx(MeanProfile().fit(np.zeros((4, 3)), np.ones((4, 2)))))
    with pytest.raises(ValueError, match=r"\(M, 3\)"):
        fast.predict(np.zeros((2, 4)))
    with pytest.raises(ValueError, match="NaN"):
        fast.predict(np.full((1, 3), np.nan))
    with pytest.raises(ValueError, match=r"\(3,\)"):
        fast.predict_one(np.zeros(4))


def test_embed_renames_every_inner_value_and_wires_the_inputs() -> None:
    """Two copies of one converted model side by side: no name clash, each fed its own input."""
    inner = Graph()
    x = inner.input("x", np.float64, 2)
    m = inner.model([inner.node("Mul", [x, inner.const(3.0)])], ["y"])
    g = Graph()
    a = g.input("a", np.float64, 2)
    y1 = g.embed(m, [a], "one")[0]
    y2 = g.embed(m, [g.node("Add", [a, g.const(1.0)])], "two")[0]
    out = g.model([g.node("Sub", [y2, y1])], ["d"])
    names = [o for n in out.graph.node for o in n.output]
    assert len(names) == len(set(names))
    from copacc.export.runtime import session
    np.testing.assert_array_equal(session(out).run(None, {"a": np.array([[1.0, 5.0]])})[0], [[3.0, 3.0]])
