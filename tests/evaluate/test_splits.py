"""The protocols' splits on known answers: the seeding rule, the class-count checks at their bounds,
the paper split's place in the scheme, grouped folds at the group bound, and immutability."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from sklearn.model_selection import StratifiedKFold, StratifiedShuffleSplit

from copacc.evaluate.splits import Split, check_class_counts, cv_splits, paper_split

Y = np.array([0] * 9 + [1] * 6 + [2] * 5)


def test_each_repeat_is_scikit_learns_stratified_k_fold_with_the_documented_seed() -> None:
    """Repeat r shuffles with ``SeedSequence([seed, r]).generate_state(1)[0] % (2**31 - 1)`` (recomputed
    here from the rule, not from the module)."""
    for seed in (0, 7, 123):
        splits = cv_splits(Y, n_folds=3, n_repeats=4, seed=seed)
        assert [(s.repeat, s.fold) for s in splits] == [(r, f) for r in range(4) for f in range(3)]
        for r in range(4):
            rs = int(np.random.SeedSequence([seed, r]).generate_state(1)[0]) % (2**31 - 1)
            want = list(StratifiedKFold(3, shuffle=True, random_state=rs).split(Y, Y))
            for f, (tr, te) in enumerate(want):
                got = splits[3 * r + f]
                np.testing.assert_array_equal(got.train, tr)
                np.testing.assert_array_equal(got.test, te)


def test_adding_repeats_keeps_the_earlier_ones_and_repeats_differ() -> None:
    few, more = cv_splits(Y, 3, 2, seed=5), cv_splits(Y, 3, 5, seed=5)
    for a, b in zip(few, more):
        np.testing.assert_array_equal(a.test, b.test)
    tests = [tuple(sorted(s.test)) for s in more if s.fold == 0]
    assert len(set(tests)) > 1


def test_class_counts_at_the_bound() -> None:
    check_class_counts(Y, 5, "x")                       # the smallest class has exactly 5: enough
    with pytest.raises(ValueError, match=r"x: the smallest class \(2\) has 5 event\(s\); .* at least 6"):
        check_class_counts(Y, 6, "x")
    cv_splits(Y, n_folds=5, n_repeats=1, seed=0)        # 5 folds, 5 in the smallest class
    with pytest.raises(ValueError, match="6-fold"):
        cv_splits(Y, n_folds=6, n_repeats=1, seed=0)
    with pytest.raises(ValueError, match="n_repeats = 0"):
        cv_splits(Y, 3, 0, seed=0)


def test_the_paper_split_is_repeat_0_fold_0_of_scikit_learns_shuffle_split() -> None:
    y = np.array([0] * 2 + [1] * 6 + [2] * 7)            # a class of exactly 2 is enough for 80/20
    (sp,) = paper_split(y, 0.2, seed=3)
    assert (sp.repeat, sp.fold) == (0, 0)
    tr, te = next(StratifiedShuffleSplit(1, test_size=0.2, random_state=3).split(y, y))
    np.testing.assert_array_equal(sp.train, tr)
    np.testing.assert_array_equal(sp.test, te)
    with pytest.raises(ValueError, match="80/20 split"):
        paper_split(np.array([0, 1, 1, 1, 2, 2]), 0.2, seed=0)


def test_grouped_folds_need_as_many_groups_as_folds() -> None:
    groups = np.array([i % 3 for i in range(len(Y))])
    splits = cv_splits(Y, n_folds=3, n_repeats=1, seed=0, groups=groups)      # exactly 3 groups: enough
    for s in splits:
        assert set(groups[s.train]).isdisjoint(groups[s.test])
    with pytest.raises(ValueError, match=r"3 group\(s\) .* fewer than protocol.n_folds = 4"):
        cv_splits(Y, n_folds=4, n_repeats=1, seed=0, groups=groups)


def test_a_split_cannot_be_changed_after_the_fact() -> None:
    sp = Split(0, 0, np.arange(3), np.arange(3, 5))
    with pytest.raises(dataclasses.FrozenInstanceError):
        sp.fold = 1
