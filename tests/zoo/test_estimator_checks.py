"""scikit-learn's estimator checks over every registered zoo component (the tslearn/sktime practice).

Each component is checked with its registry ``check_params`` (small and fast). Checks that fail for
a known reason are listed in ``EXPECTED_FAILURES`` with that reason; pytest reports them as
xfail, and one that starts passing shows up as XPASS. Components tagged ``cost: slow`` run under
``make test-all`` (``-m slow``).
"""

from __future__ import annotations

import warnings

import pytest
from sklearn.utils.estimator_checks import parametrize_with_checks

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
    assert set(EXPECTED_FAILURES) <= ids
    assert all(reason for d in EXPECTED_FAILURES.values() for reason in d.values())


@parametrize_with_checks(_instances("fast"), expected_failed_checks=_expected)
def test_fast_components_pass_sklearn_checks(estimator, check) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        check(estimator)


@pytest.mark.slow
@parametrize_with_checks(_instances("slow"), expected_failed_checks=_expected)
def test_slow_components_pass_sklearn_checks(estimator, check) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        check(estimator)
