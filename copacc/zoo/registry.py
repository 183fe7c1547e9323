"""The registry of copacc's model zoo: every component with its slot, config name and tags.

One :class:`Component` per config file: ``conf/model/<slot>/<name>.yaml`` for the stages of the
hybrid (slots ``clusterer``, ``k_selection``, ``classifier``, ``decoder``) and ``conf/model/<name>.yaml``
for whole ProfilePredictors (slot ``predictor``: the hybrid and the end-to-end baselines). The
registry drives the tests (scikit-learn's estimator checks and a fit/predict smoke test of every
component; a test checks that registry and config files agree) and the speed benchmark.

Tags
----
``paper``
    The component is the paper's choice for its slot.
``input``
    What it reads: ``profiles`` (clusterers, K selectors), ``features`` (the 11 context features),
    ``windows`` (the raw pre-manoeuvre signals, N × C × T), ``features+labels`` (decoders).
``family``
    Predictors: ``hybrid`` or ``end_to_end``.
``iterative``
    Trains by epochs and reports them to :mod:`copacc.zoo.monitor` (Optuna can prune it).
``requires``
    Third-party package beyond scikit-learn (``torch``, ``tslearn``, ``sktime``, ``xgboost``), or ``""``.
``cost``
    ``fast`` or ``slow`` (seconds per fit on tiny data: its estimator checks run under ``make test-all``).

Examples
--------
>>> [c.name for c in components("k_selection")]
['silhouette_stability', 'best_silhouette', 'bic', 'gap', 'fixed']
>>> get("predictor", "hybrid").tags["paper"]
True
>>> sorted({c.slot for c in REGISTRY})
['classifier', 'clusterer', 'decoder', 'k_selection', 'predictor']
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from importlib import import_module
from typing import Any

__all__ = ["Component", "REGISTRY", "SLOTS", "components", "get", "config_path"]

SLOTS = ("clusterer", "k_selection", "classifier", "decoder", "predictor")


def _tiny_hybrid() -> dict[str, Any]:
    from sklearn.tree import DecisionTreeClassifier

    from copacc.zoo.basic_decoders import CentroidDecoder
    from copacc.zoo.clustering import AgglomerativeClusterer
    from copacc.zoo.k_selection import FixedK
    return {"clusterer": AgglomerativeClusterer(), "k_selection": FixedK(2),
            "classifier": DecisionTreeClassifier(random_state=0), "decoder": CentroidDecoder()}


@dataclass(frozen=True)
class Component:
    """A zoo member: config ``name`` in ``slot``, its class ``target`` (dotted path) and ``tags``.

    ``check_params`` are small constructor arguments (a dict, or a callable returning one, for
    nested estimators) for fast estimator checks and smoke tests.
    """

    name: str
    slot: str
    target: str
    tags: Mapping[str, Any] = field(default_factory=dict)
    check_params: Mapping[str, Any] | Callable[[], Mapping[str, Any]] = field(default_factory=dict)

    @property
    def cls(self) -> type:
        """The component's class (imports its module)."""
        module, _, name = self.target.rpartition(".")
        return getattr(import_module(module), name)

    def build(self, **params: Any) -> Any:
        """An instance with the check parameters, updated by ``params``."""
        base = self.check_params() if callable(self.check_params) else dict(self.check_params)
        return self.cls(**{**base, **params})

    @property
    def id(self) -> str:
        return f"{self.slot}/{self.name}"


def _c(name: str, slot: str, target: str, check: Any = None, *, paper: bool = False, input: str = "",
       iterative: bool = False, requires: str = "", cost: str = "fast", family: str = "") -> Component:
    default_input = {"clusterer": "profiles", "k_selection": "profiles", "classifier": "features",
                     "decoder": "features+labels", "predictor": "features"}[slot]
    tags = {"paper": paper, "input": input or default_input, "iterative": iterative, "requires": requires,
            "cost": cost}
    if slot == "predictor":
        tags["family"] = family or "end_to_end"
    return Component(name, slot, target, tags, check or {})


_Z = "copacc.zoo."
_SK = "sklearn."
REGISTRY: tuple[Component, ...] = (
    # --- clusterers (conf/model/clusterer/)
    _c("ward", "clusterer", _Z + "clustering.AgglomerativeClusterer", paper=True),
    _c("average", "clusterer", _Z + "clustering.AgglomerativeClusterer", {"linkage": "average"}),
    _c("complete", "clusterer", _Z + "clustering.AgglomerativeClusterer", {"linkage": "complete"}),
    _c("kmeans", "clusterer", _Z + "clustering.KMeansClusterer", {"n_init": 2, "random_state": 0}),
    _c("gmm", "clusterer", _Z + "clustering.GaussianMixtureClusterer", {"n_init": 1, "random_state": 0}),
    _c("dtw_kmeans", "clusterer", _Z + "ts_clustering.TslearnKMeansClusterer",
       {"metric": "dtw", "max_iter": 3, "random_state": 0}, requires="tslearn", cost="slow"),
    _c("soft_dtw_kmeans", "clusterer", _Z + "ts_clustering.TslearnKMeansClusterer",
       {"metric": "softdtw", "max_iter": 3, "random_state": 0}, requires="tslearn", cost="slow"),
    _c("kshape", "clusterer", _Z + "ts_clustering.KShapeClusterer", {"n_clusters": 2, "max_iter": 5, "random_state": 0},
       requires="tslearn", cost="slow"),
    _c("sktime_kmedoids", "clusterer", _Z + "ts_clustering.SktimeClusterer", {"random_state": 0}, requires="sktime",
       cost="slow"),
    # --- K selection (conf/model/k_selection/)
    _c("silhouette_stability", "k_selection", _Z + "k_selection.SilhouetteStability", {"k_max": 4}, paper=True),
    _c("best_silhouette", "k_selection", _Z + "k_selection.BestSilhouette", {"k_max": 4}),
    _c("bic", "k_selection", _Z + "k_selection.BicSelection", {"k_max": 4}),
    _c("gap", "k_selection", _Z + "k_selection.GapStatistic", {"k_max": 4, "n_references": 3, "min_cluster_size": 1,
                                                               "random_state": 0}),
    _c("fixed", "k_selection", _Z + "k_selection.FixedK", {"k": 2}),
    # --- classifiers (conf/model/classifier/)
    _c("random_forest", "classifier", _SK + "ensemble.RandomForestClassifier",
       {"n_estimators": 20, "random_state": 0}, paper=True),
    _c("xgboost", "classifier", "xgboost.XGBClassifier", {"n_estimators": 20, "n_jobs": 1, "random_state": 0},
       requires="xgboost"),
    _c("hist_gradient_boosting", "classifier", _SK + "ensemble.HistGradientBoostingClassifier",
       {"max_iter": 20, "random_state": 0}),
    _c("logistic_regression", "classifier", _Z + "classifiers.ScaledLogisticRegression"),
    _c("knn", "classifier", _Z + "classifiers.ScaledKNeighborsClassifier"),
    _c("minirocket", "classifier", _Z + "classifiers.WindowRocketClassifier", {"random_state": 0},
       input="windows", requires="sktime", cost="slow"),
    # --- residual decoders (conf/model/decoder/)
    _c("none", "decoder", _Z + "basic_decoders.CentroidDecoder"),
    _c("ridge", "decoder", _Z + "basic_decoders.RidgeDecoder"),
    _c("knn", "decoder", _Z + "basic_decoders.KnnDecoder"),
    _c("mlp", "decoder", _Z + "basic_decoders.MlpDecoder", {"max_iter": 50, "random_state": 0}),
    _c("gpr", "decoder", _Z + "gp_decoder.GprDecoder", {"n_components": 2, "random_state": 0}, cost="slow"),
    _c("cnn1d", "decoder", _Z + "decoders.Cnn1dDecoder", {"max_epochs": 2, "n_augment": 1, "random_state": 0},
       paper=True, iterative=True, requires="torch", cost="slow"),
    _c("cnn1d_soft_dtw", "decoder", _Z + "decoders.Cnn1dDecoder",
       {"max_epochs": 2, "n_augment": 1, "loss": "soft_dtw", "random_state": 0}, iterative=True,
       requires="torch", cost="slow"),
    # --- ProfilePredictors (conf/model/<name>.yaml)
    _c("hybrid", "predictor", _Z + "pipeline.HybridProfilePredictor", _tiny_hybrid, paper=True, family="hybrid"),
    _c("mean", "predictor", _Z + "end_to_end.MeanProfile"),
    _c("ridge", "predictor", _Z + "end_to_end.RidgeProfile"),
    _c("knn", "predictor", _Z + "end_to_end.KnnProfile"),
    _c("gpr", "predictor", _Z + "probabilistic.GprProfile", {"n_components": 3, "random_state": 0}, cost="slow"),
    _c("gmr", "predictor", _Z + "probabilistic.GmrProfile", {"n_components": 2, "random_state": 0}),
    _c("mlp", "predictor", _Z + "mlp_profile.MlpProfile", {"max_epochs": 100, "random_state": 0},
       iterative=True, requires="torch", cost="slow"),
)


def components(slot: str | None = None, **tags: Any) -> list[Component]:
    """Registered components of ``slot`` (all slots if None) whose tags equal ``tags``."""
    if slot is not None and slot not in SLOTS:
        raise ValueError(f"slot = {slot!r} is invalid: expected one of {SLOTS}")
    return [c for c in REGISTRY if (slot is None or c.slot == slot)
            and all(c.tags.get(k) == v for k, v in tags.items())]


def get(slot: str, name: str) -> Component:
    """The component ``name`` of ``slot``; a clear error listing the names otherwise."""
    for c in components(slot):
        if c.name == name:
            return c
    raise KeyError(f"no {slot} named {name!r} in the zoo; registered: {[c.name for c in components(slot)]}")


def config_path(c: Component) -> str:
    """The component's config file relative to ``conf/``."""
    return f"model/{c.name}.yaml" if c.slot == "predictor" else f"model/{c.slot}/{c.name}.yaml"
