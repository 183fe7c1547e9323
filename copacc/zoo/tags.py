"""Component tags and test parameters, declared on the classes (the sktime pattern).

Every zoo class carries ``_tags`` (merged along its bases, the nearest class winning) and a
``get_test_params()`` classmethod (small constructor arguments for the estimator checks and the smoke
tests). :func:`class_tags` and :func:`test_params` read them; scikit-learn and xgboost classes,
which carry no copacc tags, are described in :data:`THIRD_PARTY`. The registry
(:mod:`copacc.zoo.registry`) is built from the config files and these.

Tags
----
``input``
    What it reads: ``profiles`` (clusterers, K selectors), ``features`` (the 11 context features),
    ``windows`` (the raw pre-manoeuvre signals, N × C × T), ``features+labels`` (decoders).
``iterative``
    Trains by epochs and reports them to :mod:`copacc.zoo.monitor` (Optuna can prune it).
``requires``
    Third-party package beyond scikit-learn (``torch``, ``tslearn``, ``sktime``, ``xgboost``), or ``""``.
``cost``
    ``fast`` or ``slow`` (seconds per fit on tiny data: its estimator checks run under ``make test-slow``).
``family``
    ProfilePredictors: ``hybrid`` or ``end_to_end`` (``""`` for stages).
``onnx``
    Classifiers, decoders and ProfilePredictors: :func:`copacc.export.onnx_export.to_onnx` exports a
    fitted model that uses it (``False``, the default, for a class the exporter does not know:
    ``to_onnx`` then refuses, naming the class, and ``tests/export`` checks exactly that).
``predict_dist``
    ProfilePredictors: ``predict_dist(X)`` returns a predictive distribution
    (:class:`~copacc.zoo.distribution.ProfileDistribution`); set by
    :class:`~copacc.zoo.distribution.PredictiveDistributionMixin`.

Examples
--------
>>> from copacc.zoo.cnn_decoder import Cnn1dDecoder
>>> class_tags(Cnn1dDecoder)["iterative"], class_tags(Cnn1dDecoder)["input"]
(True, 'features+labels')
>>> from sklearn.ensemble import RandomForestClassifier
>>> test_params(RandomForestClassifier)
{'n_estimators': 20, 'random_state': 0}
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

__all__ = ["TAG_DEFAULTS", "TAG_VALUES", "THIRD_PARTY", "check_tags", "class_tags", "test_params", "dotted"]

#: the tags of a class that declares none
TAG_DEFAULTS: Mapping[str, Any] = {"input": "features", "iterative": False, "requires": "", "cost": "fast",
                                   "family": "", "predict_dist": False, "onnx": False}

#: the tag vocabulary: every tag a class may declare and the values it may take (a misspelt tag or
#: value is an error, not a silently ignored key; sktime checks its tags the same way)
TAG_VALUES: Mapping[str, tuple[Any, ...]] = {
    "input": ("profiles", "features", "windows", "features+labels"),
    "iterative": (False, True),
    "requires": ("", "torch", "tslearn", "sktime", "xgboost"),
    "cost": ("fast", "slow"),
    "family": ("", "hybrid", "end_to_end"),
    "predict_dist": (False, True),
    "onnx": (False, True),
}


def check_tags(tags: Mapping[str, Any], where: str, vocabulary: Mapping[str, tuple[Any, ...]] = TAG_VALUES) -> None:
    """Raise ValueError naming ``where`` when a tag of ``tags`` is not in ``vocabulary`` or has a value
    it does not allow.

    Examples
    --------
    >>> check_tags({"cost": "slow"}, "MyDecoder")
    >>> check_tags({"iterativ": True}, "MyDecoder")
    Traceback (most recent call last):
    ...
    ValueError: MyDecoder: unknown tag 'iterativ' (did you mean 'iterative'?); the tags are ['input', 'iterative', 'requires', 'cost', 'family', 'predict_dist', 'onnx']
    """
    import difflib

    for name, value in tags.items():
        if name not in vocabulary:
            close = difflib.get_close_matches(name, list(vocabulary), n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise ValueError(f"{where}: unknown tag {name!r}{hint}; the tags are {list(vocabulary)}")
        allowed = vocabulary[name]
        if not any(value == a and type(value) is type(a) for a in allowed):
            raise ValueError(f"{where}: tag {name!r} = {value!r}, expected one of {list(allowed)}")

#: classes from other packages used as zoo members: (tags, test parameters)
THIRD_PARTY: Mapping[str, tuple[Mapping[str, Any], Mapping[str, Any]]] = {
    "sklearn.ensemble.RandomForestClassifier": ({"onnx": True}, {"n_estimators": 20, "random_state": 0}),
    # skl2onnx 1.20's converter fails on scikit-learn 1.9's fitted model (a bool where ONNX wants an int)
    "sklearn.ensemble.HistGradientBoostingClassifier": ({}, {"max_iter": 20, "random_state": 0}),
    # skl2onnx needs onnxmltools' converter for it, not a dependency
    "xgboost.XGBClassifier": ({"requires": "xgboost"}, {"n_estimators": 20, "n_jobs": 1, "random_state": 0}),
}


def dotted(cls: type) -> str:
    """The public dotted name of a class (``sklearn.ensemble.RandomForestClassifier``, not its private module)."""
    module = cls.__module__
    if module.startswith("sklearn."):
        module = ".".join(module.split(".")[:2])
    if module.startswith("xgboost."):
        module = "xgboost"
    return f"{module}.{cls.__qualname__}"


def class_tags(cls: type | Any) -> dict[str, Any]:
    """The tags of a class (or of an instance's class): defaults, then ``_tags`` of its bases, nearest last.

    Raises ValueError naming the class whose ``_tags`` holds a tag or value outside :data:`TAG_VALUES`.
    """
    cls = cls if isinstance(cls, type) else type(cls)
    tags = dict(TAG_DEFAULTS)
    if dotted(cls) in THIRD_PARTY:
        check_tags(THIRD_PARTY[dotted(cls)][0], f"THIRD_PARTY[{dotted(cls)!r}]")
        tags.update(THIRD_PARTY[dotted(cls)][0])
    for base in reversed(cls.__mro__):
        own = base.__dict__.get("_tags", {})
        check_tags(own, f"{dotted(base)}._tags")
        tags.update(own)
    return tags


def test_params(cls: type) -> dict[str, Any]:
    """Small constructor arguments of ``cls`` for checks (``cls.get_test_params()``, or :data:`THIRD_PARTY`)."""
    if "get_test_params" in dir(cls):
        return dict(cls.get_test_params())
    if dotted(cls) in THIRD_PARTY:
        return dict(THIRD_PARTY[dotted(cls)][1])
    return {}


test_params.__test__ = False        # not a pytest test, whatever imports it
