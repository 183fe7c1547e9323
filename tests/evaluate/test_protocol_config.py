"""The protocol's settings at their bounds: what is accepted and what is an error naming the key."""

from __future__ import annotations

import pytest

from copacc.evaluate.protocol import ProtocolConfig


@pytest.mark.parametrize("kw", [
    {"test_size": 0.01}, {"test_size": 0.99}, {"n_folds": 2}, {"n_repeats": 1}, {"n_overlays": 0},
    {"name": "cv", "group_by": "trip"}, {"name": "cv", "group_by": "driver"}, {"test_labels": "oracle"},
    {"cluster_scope": "all"},
])
def test_values_at_the_bounds_are_accepted(kw) -> None:
    cfg = ProtocolConfig(**kw)
    assert all(getattr(cfg, k) == v for k, v in kw.items())


@pytest.mark.parametrize("kw, key", [
    ({"name": "holdout"}, "name"), ({"test_labels": "truth"}, "test_labels"), ({"cluster_scope": "x"}, "cluster_scope"),
    ({"name": "cv", "group_by": "day"}, "group_by"), ({"test_size": 0.0}, "test_size"), ({"test_size": 1.0}, "test_size"),
    ({"n_folds": 1}, "n_folds"), ({"n_folds": 2.5}, "n_folds"), ({"n_repeats": 0}, "n_repeats"),
    ({"n_repeats": 1.5}, "n_repeats"), ({"n_overlays": -1}, "n_overlays"), ({"n_overlays": 0.5}, "n_overlays"),
    ({"group_by": "trip"}, "group_by"),
])
def test_values_past_the_bounds_are_errors_naming_the_key(kw, key) -> None:
    with pytest.raises(ValueError, match=rf"protocol\.{key} = "):
        ProtocolConfig(**kw)
