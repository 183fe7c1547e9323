"""``make personalise``'s task: the validation and the closed loop over twin seeds (its page:
:mod:`copacc.report.personalise`).

:func:`run_seeds` runs :func:`copacc.run.validate.run_validation` and
:func:`copacc.run.closed_loop.run_closed_loop` for each seed (each its own twin data set; MLflow
experiment ``personalise``); :func:`from_store` reads the newest runs of those seeds back.

Examples
--------
>>> EXPERIMENT
'personalise'
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from pathlib import Path
from typing import Any

__all__ = ["run_seeds", "from_store", "controller_order", "EXPERIMENT"]

_log = logging.getLogger("copacc.personalise")
EXPERIMENT = "personalise"


def run_seeds(seeds: Sequence[int], overrides: Sequence[str] = ()) -> list[dict[str, Any]]:
    """Validation and closed loop for every seed; one dict per seed (run ids, metrics, seconds)."""
    from hydra import compose, initialize_config_dir

    from copacc.paths import CONF_DIR
    from copacc.run.closed_loop import run_closed_loop
    from copacc.run.validate import run_validation
    out = []
    for s in seeds:
        with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
            cfg = compose("validate", overrides=[f"seed={int(s)}", f"experiment_name={EXPERIMENT}", "progress=false",
                                               *overrides])
        run_dir = Path("outputs") / "personalise" / f"seed{int(s)}"
        _log.info("seed %d: validation", s)
        v = run_validation(cfg, run_dir)
        _log.info("seed %d: closed loop", s)
        c = run_closed_loop(cfg, run_dir)
        out.append({"seed": int(s), "validate": v, "closed_loop": c, "run_dir": run_dir})
    return out


def controller_order(names: Sequence[str], label: str) -> list[str]:
    """Controllers as the closed loop runs them: generic, the model, the baselines, oracle, then each ``_assist``.

    >>> controller_order(["oracle", "mlp_assist", "hybrid", "generic", "generic_assist", "mlp"], "hybrid")
    ['generic', 'hybrid', 'mlp', 'oracle', 'generic_assist', 'mlp_assist']
    """
    def key(c: str) -> tuple[int, int, str]:
        base = c[: -len("_assist")] if c.endswith("_assist") else c
        rank = {"generic": 0, label: 1, "oracle": 3}.get(base, 2)
        return (int(c.endswith("_assist")), rank, base)
    return sorted(names, key=key)


def from_store(seeds: Sequence[int], experiment: str = EXPERIMENT, figures: Path | None = None) -> list[dict[str, Any]]:
    """The newest FINISHED validation and closed-loop runs of each seed in ``experiment``, shaped as
    :func:`run_seeds` returns them; the first seed's figures are downloaded into ``figures``."""
    from types import SimpleNamespace

    from copacc import tracking
    tracking.setup(experiment)
    out = []
    for s in seeds:
        got = {}
        for task in ("validate", "closed_loop"):
            runs = [r for r in tracking.find_runs(experiment, {"task": task}) if r.data.params.get("seed") == str(int(s))]
            if not runs:
                raise ValueError(f"no FINISHED {task} run of seed {s} in MLflow experiment {experiment!r}: run "
                                 f"`make personalise` (or python -m copacc.cli.personalise --seeds {s})")
            r = runs[0]
            m = dict(r.data.metrics)
            got[task] = SimpleNamespace(run_id=r.info.run_id, metrics=m, rule=r.data.tags.get("potential_override_rule", ""),
                                        seconds=sum(v for k, v in m.items() if k.startswith("time/")),
                                        label=r.data.tags.get("family", ""))
        c = got["closed_loop"]
        names = {k.split("/")[1] for k in c.metrics if k.endswith("/override_rate") and k.startswith("closed_loop/")}
        c.controllers = controller_order(sorted(names), c.label)
        run_dir = Path(figures or ".") / f"seed{int(s)}"
        if figures is not None and not out:
            for task in ("validate", "closed_loop"):
                for name in tracking.list_artifacts(got[task].run_id, "figures"):
                    tracking.download_artifact(got[task].run_id, name, run_dir / "figures")
        out.append({"seed": int(s), "validate": got["validate"], "closed_loop": c, "run_dir": run_dir})
    return out


