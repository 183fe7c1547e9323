"""The mutation runner's mutants (``tests/mutants.py``): each is one change at its stated place, the
skipped lines are not mutated, and a run of survivors only refuses stored results of another source."""

from __future__ import annotations

import ast
import copy
import json
from dataclasses import asdict

import pytest

from tests import mutants as mt

MODULE = "copacc/evaluate/splits.py"


def test_every_mutant_is_one_change_on_its_own_line() -> None:
    muts, hows = mt.mutants_of(MODULE)
    tree = ast.parse((mt.ROOT / MODULE).read_text())
    base = ast.dump(tree)
    assert len(muts) > 10 and [m.index for m in muts] == list(range(len(muts)))
    for m, how in zip(muts, hows):
        mutated = mt._Mutate(*how).visit(copy.deepcopy(tree))
        assert ast.dump(mutated) != base, m
        new = ast.unparse(mutated).splitlines()
        old = ast.unparse(tree).splitlines()
        changed = [i for i, (a, b) in enumerate(zip(old, new)) if a != b]
        assert len(changed) == 1 or len(old) != len(new), m          # one line (or a dropped 'not x')
    lines = (mt.ROOT / MODULE).read_text().splitlines()
    assert all(m.source_line == lines[m.line - 1].strip() for m in muts)


def test_messages_and_log_calls_are_not_mutated() -> None:
    src = ("import logging\n_log = logging.getLogger('x')\n"
           "def f(x):\n    if x > 1:\n        _log.info('%d > %d', x, 1)\n"
           "        raise ValueError(f'x = {x + 1} > 1')\n    return x * 2\n")
    found = {(n.lineno, what) for n, what, _ in mt._candidates(ast.parse(src))}
    assert found == {(4, "> -> >="), (4, "1 -> 2"), (7, "* -> /"), (7, "2 -> 3")}


def test_a_survivors_run_keeps_the_stored_outcomes_of_the_same_source_only(tmp_path) -> None:
    muts, _ = mt.mutants_of(MODULE)
    stored = [asdict(m) | {"outcome": "survived" if m.index % 3 == 0 else "killed"} for m in muts]
    (tmp_path / "splits.json").write_text(json.dumps(stored))
    keep = mt._previous(MODULE, tmp_path, muts)
    assert sorted(keep) == [m.index for m in muts if m.index % 3 != 0]
    stored[0]["source_line"] = "something else"
    (tmp_path / "splits.json").write_text(json.dumps(stored))
    with pytest.raises(ValueError, match="another version of copacc/evaluate/splits.py"):
        mt._previous(MODULE, tmp_path, muts)
    with pytest.raises(FileNotFoundError, match="run it once without --survivors"):
        mt._previous("copacc/evaluate/protocol.py", tmp_path / "none", muts)


def test_the_kill_rates_in_docs_testing_are_the_stored_runs() -> None:
    """docs/testing.md's table is the one of docs/mutants/*.json (``python -m tests.mutants`` writes both)."""
    out = mt.ROOT / "docs" / "mutants"
    stored = mt.stored_results(out)
    assert set(stored) == set(mt.MODULES), "a module of MODULES has no stored run: python -m tests.mutants"
    text = (mt.ROOT / "docs" / "testing.md").read_text()
    a, b = (text.index(m) for m in mt.SUMMARY_BLOCK)
    assert text[a + len(mt.SUMMARY_BLOCK[0]):b].strip() == mt.summary(stored)
    assert all(m.outcome in ("killed", "survived", "timeout") for ms in stored.values() for m in ms)
