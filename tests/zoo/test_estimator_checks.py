"""scikit-learn's estimator checks over every registered zoo component (the tslearn/sktime practice).

Each component is checked with its registry ``check_params`` (small and fast). Checks that fail for
a known reason are listed in ``EXPECTED_FAILURES`` with that reason; pytest reports them as
xfail, and one that starts passing shows up as XPASS.

The fast tier runs :data:`CONTRACT_CHECKS` on the fast components: the checks that guard the
component contract copacc relies on (``__init__`` only stores, ``get_params`` / ``set_params`` /
``clone``, ``fit`` returns self, learned state in ``_`` attributes, ``random_state``, ``n_features_in_``,
unfitted errors, pickling for MLflow, tags, NaN refused). The slow tier runs every other check of the
fast components and every check of the components tagged ``cost: slow``.
"""

from __future__ import annotations

import warnings

import pytest
from sklearn.utils.estimator_checks import estimator_checks_generator

from copacc.zoo.registry import REGISTRY

_RF_SW = ("bootstrap resampling with sample weights is not equivalent to repeating samples; scikit-learn "
          "lists the same expected failure for its RandomForestClassifier")
_XGB = "xgboost's XGBClassifier (third party) is not fully scikit-learn compliant: "
_XGB_CLASSES = _XGB + "it needs labels 0..K-1 (the hybrid's cluster labels always are)"

#: component id -> {check name: reason}
EXPECTED_FAILURES: dict[str, dict[str, str]] = {
    "classifier/random_forest": {
        "check_sample_weight_equivalence_on_dense_data": _RF_SW,
        "check_sample_weight_equivalence_on_sparse_data": _RF_SW,
    },
    "clusterer/kshape": {
        "check_clustering": "k-Shape clusters by shape (z-normalised series); the check's blobs differ in "
                            "position only, which k-Shape by design cannot separate",
    },
    "classifier/xgboost": {
        "check_estimators_overwrite_params": _XGB + "fit sets `objective` from the number of classes",
        "check_dont_overwrite_parameters": _XGB + "fit sets public attributes",
        "check_estimators_dtypes": _XGB_CLASSES,
        "check_sample_weights_pandas_series": _XGB + "sample_weight must be an array, not a pandas Series",
        "check_sample_weights_not_an_array": _XGB_CLASSES,
        "check_all_zero_sample_weights_error": _XGB + "its error for all-zero weights has another wording",
        "check_sample_weights_shape": _XGB_CLASSES,
        "check_sample_weights_not_overwritten": _XGB_CLASSES,
        "check_sample_weight_equivalence_on_dense_data": _XGB + "weights are not equivalent to repetition (histogram bins)",
        "check_sample_weight_equivalence_on_sparse_data": _XGB + "weights are not equivalent to repetition (histogram bins)",
        "check_classifier_data_not_an_array": _XGB_CLASSES,
        "check_classifiers_classes": _XGB_CLASSES + "; string labels are refused",
        "check_classifiers_multilabel_output_format_predict": _XGB + "predict returns float labels for multilabel targets",
        "check_fit2d_1sample": _XGB + "its error for one sample has another wording",
        "check_fit2d_1feature": _XGB + "its error for one feature has another wording",
    },
}


#: the checks of the fast tier (see the module docstring)
CONTRACT_CHECKS = frozenset({
    "check_estimator_cloneable", "check_estimator_repr", "check_no_attributes_set_in_init",
    "check_parameters_default_constructible", "check_do_not_raise_errors_in_init_or_set_params",
    "check_get_params_invariance", "check_set_params", "check_estimators_overwrite_params",
    "check_dont_overwrite_parameters", "check_estimators_fit_returns_self", "check_fit_idempotent",
    "check_n_features_in", "check_n_features_in_after_fitting", "check_estimators_unfitted",
    "check_fit_check_is_fitted", "check_estimators_pickle", "check_dict_unchanged", "check_valid_tag_types",
    "check_estimator_tags_renamed", "check_mixin_order", "check_estimators_nan_inf", "check_fit2d_predict1d",
})


def _instances(cost: str) -> list:
    out = []
    for c in REGISTRY:
        if c.tags["cost"] != cost:
            continue
        est = c.build()
        est.__dict__["_registry_id"] = c.id        # not a parameter: lets the callback find the entry
        out.append(est)
    return out


def _expected(est) -> dict[str, str]:
    return EXPECTED_FAILURES.get(est.__dict__.get("_registry_id", ""), {})


def test_expected_failures_name_registered_components() -> None:
    ids = {c.id for c in REGISTRY}
    assert set(EXPECTED_FAILURES) <= ids and set(_JIT) <= ids
    assert all(reason for d in EXPECTED_FAILURES.values() for reason in d.values())


def _check_name(check) -> str:
    return getattr(check, "func", check).__name__


#: slow components whose first fit compiles numba kernels (tslearn, sktime: 5-30 s a process): their
#: contract checks run in the slow tier with the rest of their checks
_JIT = ("clusterer/dtw_kmeans", "clusterer/kshape", "clusterer/soft_dtw_kmeans", "clusterer/sktime_kmedoids",
        "classifier/minirocket")


def _params(cost: str, keep, jit: bool | None = None) -> list:
    """pytest params (estimator, check) of the components of ``cost`` whose check name ``keep`` accepts
    (``jit``: only the :data:`_JIT` ones, or only the others); expected failures carry their xfail mark
    (scikit-learn's :func:`estimator_checks_generator`)."""
    out = []
    for est in _instances(cost):
        if jit is not None and (est.__dict__["_registry_id"] in _JIT) != jit:
            continue
        for item in estimator_checks_generator(est, legacy=True, expected_failed_checks=_expected(est), mark="xfail"):
            values, marks = (item.values, item.marks) if hasattr(item, "values") else (item, ())
            check = values[1]
            name = _check_name(check)
            if keep(name):
                kw = ",".join(f"{k}={v}" for k, v in sorted(getattr(check, "keywords", {}).items()))
                out.append(pytest.param(*values, marks=marks, id=f"{est.__dict__['_registry_id']}-{name}({kw})"))
    return out


def _run(estimator, check) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        check(estimator)


def test_the_contract_checks_are_checks_scikit_learn_runs() -> None:
    """A renamed or dropped scikit-learn check must not silently leave the fast tier."""
    names = {_check_name(c) for est in _instances("fast") for _, c in
             (v.values if hasattr(v, "values") else v for v in estimator_checks_generator(est, legacy=True))}
    assert CONTRACT_CHECKS <= names, sorted(CONTRACT_CHECKS - names)


@pytest.mark.parametrize("estimator, check", _params("fast", lambda n: n in CONTRACT_CHECKS))
def test_fast_components_keep_the_component_contract(estimator, check) -> None:
    _run(estimator, check)


@pytest.mark.slow
@pytest.mark.parametrize("estimator, check", _params("fast", lambda n: n not in CONTRACT_CHECKS))
def test_fast_components_pass_the_other_sklearn_checks(estimator, check) -> None:
    _run(estimator, check)


@pytest.mark.parametrize("estimator, check", _params("slow", lambda n: n in CONTRACT_CHECKS, jit=False))
def test_slow_components_keep_the_component_contract(estimator, check) -> None:
    _run(estimator, check)


@pytest.mark.slow
@pytest.mark.parametrize("estimator, check", _params("slow", lambda n: n not in CONTRACT_CHECKS, jit=False)
                         + _params("slow", lambda n: True, jit=True))
def test_slow_components_pass_the_other_sklearn_checks(estimator, check) -> None:
    _run(estimator, check)
