"""``make personalise``: the validation and the closed loop over twin seeds, and the page that reports them.

:func:`run_seeds` runs :func:`copacc.run.validate.run_validation` and
:func:`copacc.run.closed_loop.run_closed_loop` for each seed (each its own twin data set; MLflow
experiment ``personalise``); :func:`write_report` writes ``docs/personalisation.md`` (every number
with its seed range and, per seed, its bootstrap interval), copies the figures of the first seed
to ``docs/personalisation/`` and replaces the README block between ``<!-- personalise:headline -->``
markers. Every number on the page is what those runs measured; rerun ``make personalise``.

Examples
--------
>>> spread([0.5, 0.7, 0.6])
'0.6 [0.5, 0.7]'
"""

from __future__ import annotations

import datetime as _dt
import logging
import shutil
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["run_seeds", "from_store", "write_report", "spread", "controller_order", "EXPERIMENT"]

_log = logging.getLogger("copacc.personalise")
EXPERIMENT = "personalise"
_START, _END = "<!-- personalise:headline -->", "<!-- /personalise:headline -->"


def spread(values: Sequence[float], fmt: str = "{:.3g}") -> str:
    """``mean [min, max]`` over seeds."""
    v = np.asarray(values, float)
    return f"{fmt.format(v.mean())} [{fmt.format(v.min())}, {fmt.format(v.max())}]"


def run_seeds(seeds: Sequence[int], overrides: Sequence[str] = ()) -> list[dict[str, Any]]:
    """Validation and closed loop for every seed; one dict per seed (run ids, metrics, seconds)."""
    from hydra import compose, initialize_config_dir

    from copacc.paths import CONF_DIR
    from copacc.run.closed_loop import run_closed_loop
    from copacc.run.validate import run_validation
    out = []
    for s in seeds:
        with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
            cfg = compose("config", overrides=[f"seed={int(s)}", f"experiment_name={EXPERIMENT}", "progress=false",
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


def _ci(m: dict[str, float], key: str, fmt: str = "{:.2f}") -> str:
    return f"{fmt.format(m[key])} [{fmt.format(m[key + '_lo'])}, {fmt.format(m[key + '_hi'])}]"


def write_report(results: list[dict[str, Any]], docs: Path = Path("docs"), readme: Path | None = Path("README.md"),
                 command: str = "make personalise") -> Path:
    """Write the page, its figures and the README block (module docstring)."""
    from copacc.data.profiles import DESCRIPTOR_NAMES
    from copacc.run.results import replace_block
    V = [r["validate"].metrics for r in results]
    C = [r["closed_loop"].metrics for r in results]
    seeds = [r["seed"] for r in results]
    controllers = results[0]["closed_loop"].controllers
    models = sorted({k.split("/")[2] for k in V[0] if k.startswith("validate/truth/")} - {"acc", "onset"})
    label = results[0]["closed_loop"].controllers[1]      # the order of controller_order: generic, the model, ...
    fig_dir = docs / "personalisation"
    fig_dir.mkdir(parents=True, exist_ok=True)
    for name in ("validate_distributions", "validate_pairs", "closed_loop"):
        for ext in (".png", ".svg"):
            src = Path(results[0]["run_dir"]) / "figures" / f"{name}{ext}"
            if src.is_file():
                shutil.copyfile(src, fig_dir / f"{name}{ext}")
    sd = ", ".join(str(s) for s in seeds)
    lines = ["# Does it personalise? Validation on forced-ACC contexts and the closed loop", "",
             f"Generated by `{command}` on {_dt.date.today().isoformat()} (twin seeds {sd}; MLflow experiment "
             f"`{EXPERIMENT}`). Do not edit: rerun the command. Numbers are **mean [min, max] over the seeds**; "
             "per-seed tables give the 95 % bootstrap interval over events or overtakes.", ""]
    lines += ["## 1. Potential-override contexts", "",
              f"Rule (seed {seeds[0]}): {results[0]['validate'].rule}.", "",
              "| seed | forced-ACC events | selected | precision vs truth `would_override` | recall |", "|---|---|---|---|---|"]
    for s, m in zip(seeds, V):
        lines.append(f"| {s} | {m['validate/rule/n_forced']:.0f} | {m['validate/rule/n_selected']:.0f} | "
                     f"{m.get('validate/rule/truth_precision', float('nan')):.2f} | {m.get('validate/rule/truth_recall', float('nan')):.2f} |")
    lines += ["", "## 2. Distributional validation (the paper's box plots)", "",
              "Mean per group; for the baseline and predicted groups, the Wasserstein distance W1 and the KS "
              "statistic to the actual overrides (lower = closer to what the driver did).", "",
              "| group | " + " | ".join(f"{q}" for q in DESCRIPTOR_NAMES) + " | " +
              " | ".join(f"W1 {q}" for q in DESCRIPTOR_NAMES) + " | " + " | ".join(f"KS {q}" for q in DESCRIPTOR_NAMES) + " |",
              "|---" * (1 + 3 * len(DESCRIPTOR_NAMES)) + "|"]
    for g in ("baseline", "override", "predicted"):
        cells = [spread([m[f"validate/{g}/{q}"] for m in V]) for q in DESCRIPTOR_NAMES]
        for kind in ("wasserstein", "ks"):
            cells += ["" if g == "override" else spread([m[f"validate/{g}/{kind}_{q}"] for m in V]) for q in DESCRIPTOR_NAMES]
        lines.append(f"| {g} | " + " | ".join(cells) + " |")
    lines += ["", "![distributions](personalisation/validate_distributions.png)", "",
              "![matched pairs](personalisation/validate_pairs.png)", "",
              "## 3. Against the driver's desired profile (twin truth)", "",
              "On every potential-override event: error of each profile against what the driver wanted, on the "
              "common window (module `copacc.evaluate.counterfactual`). Ratio = model MAE / ACC MAE (< 1: closer "
              "to the driver's wish than the ACC).", "",
              "| profile | MAE (m/s²) | DTW | peak error (m/s²) | velocity-gained error (m/s) | MAE / ACC MAE | per seed [95 % CI] |",
              "|---|---|---|---|---|---|---|"]
    for name in ["acc", *models]:
        p = f"validate/truth/{name}/"
        row = [spread([m[p + k] for m in V]) for k in ("mae", "dtw", "peak_accel_err", "velocity_gained_err")]
        if name == "acc":
            row += ["1", ""]
        else:
            row += [spread([m[p + "mae_ratio_to_acc"] for m in V], "{:.2f}"),
                    "; ".join(_ci(m, p + "mae_ratio_to_acc") for m in V)]
        lines.append(f"| {name}{' (model)' if name == label else ''} | " + " | ".join(row) + " |")
    onset = sorted({k.rsplit("_at_", 1)[1] for k in V[0] if k.startswith("validate/truth/onset/")}, key=lambda x: float(x[:-1]))
    if onset:
        lines += ["", "What the models learn against what the driver wanted: on the override events, the mean executed "
                  "acceleration (the EventSet's profiles) and the mean desired acceleration (truth), m/s², at times after t0:", "",
                  "| | " + " | ".join(onset) + " |", "|---" * (1 + len(onset)) + "|"]
        for kind in ("executed", "desired"):
            lines.append(f"| {kind} | " + " | ".join(spread([m[f'validate/truth/onset/{kind}_at_{t}'] for m in V], '{:.2f}')
                                                      for t in onset) + " |")
    lines += ["", "## 4. Closed loop: the shared-control trip re-run", "",
              "`_assist`: the ACC's overtaking assist is on while the reference runs (only collision avoidance inside "
              "0.8 s holds it back); `generic_assist` is the assist alone (the control). Override rate = share of the "
              "trip's overtakes in which the simulated driver still pressed the throttle.", "",
              "| controller | override rate | reduction vs generic | time to pass (s) | max jerk (m/s³) | "
              "min time headway (s) | min TTC (s) | collisions | limit violations | refs clipped / refused | presses while following |",
              "|---|---|---|---|---|---|---|---|---|---|---|"]
    for c in controllers:
        p = f"closed_loop/{c}/"
        red = "" if c == "generic" else spread([m[p + "override_rate_reduction"] for m in C], "{:.2f}")
        lines.append(f"| {c} | {spread([m[p + 'override_rate'] for m in C], '{:.2f}')} | {red} | "
                     f"{spread([m[p + 'pass_time_s'] for m in C], '{:.1f}')} | {spread([m[p + 'max_jerk_mps3'] for m in C], '{:.2f}')} | "
                     f"{spread([m[p + 'min_time_headway_s'] for m in C], '{:.2f}')} | {spread([m[p + 'min_ttc_s'] for m in C], '{:.1f}')} | "
                     f"{sum(m[p + 'collisions'] for m in C):.0f} | {sum(m[p + 'limit_violations'] for m in C):.0f} | "
                     f"{sum(m[p + 'references_clipped'] for m in C):.0f} / {sum(m[p + 'references_refused'] for m in C):.0f} | "
                     f"{spread([m[p + 'presses_while_following'] for m in C], '{:.2f}')} |")
    lines += ["", "Per seed, override rate [95 % bootstrap CI over overtakes]:", "",
              "| controller | " + " | ".join(f"seed {s}" for s in seeds) + " |", "|---" * (1 + len(seeds)) + "|"]
    for c in controllers:
        lines.append(f"| {c} | " + " | ".join(_ci(m, f"closed_loop/{c}/override_rate") for m in C) + " |")
    lines += ["", "![closed loop](personalisation/closed_loop.png)", "",
              "Time per seed (s): " + "; ".join(f"seed {r['seed']}: validation {r['validate'].seconds:.0f}, closed loop "
                                              f"{r['closed_loop'].seconds:.0f}" for r in results), ""]
    page = docs / "personalisation.md"
    page.write_text("\n".join(lines) + "\n")
    if readme is not None and readme.is_file():
        readme.write_text(replace_block(readme.read_text(), _headline(V, C, label, seeds, command), _START, _END))
    return page


def _headline(V: list[dict[str, float]], C: list[dict[str, float]], label: str, seeds: Sequence[int], command: str) -> str:
    """The README block: the three answers the closed-loop issue asks for, in numbers."""
    r = [m[f"validate/truth/{label}/mae_ratio_to_acc"] for m in V]
    closer = "closer to" if max(r) < 1 else ("not closer to" if min(r) >= 1 else "not consistently closer to")
    rate = lambda c: spread([m[f"closed_loop/{c}/override_rate"] for m in C], "{:.2f}")
    val = lambda c, k, f="{:.2f}": spread([m[f"closed_loop/{c}/{k}"] for m in C], f)
    has = lambda c: f"closed_loop/{c}/override_rate" in C[0]
    rows = [c for c in ("generic", label, "oracle", "generic_assist", f"{label}_assist", "oracle_assist") if has(c)]
    out = [f"Measured by `{command}` on twin seeds {', '.join(map(str, seeds))}; mean [min, max] over seeds; "
           "details and figures in [docs/personalisation.md](docs/personalisation.md).", "",
           f"- On the forced-ACC events in potential-override contexts, the {label}'s profiles are **{closer}** the "
           f"driver's desired profiles than the ACC's own: MAE ratio model / ACC = {spread(r, '{:.2f}')}.",
           "", "| controller (closed loop) | override rate | time to pass (s) | max jerk (m/s³) | min time headway (s) | "
           "min TTC (s) | collisions / limit violations |", "|---|---|---|---|---|---|---|"]
    def diff(a: str, b: str, k: str) -> np.ndarray:
        return np.array([m[f"closed_loop/{a}/{k}"] - m[f"closed_loop/{b}/{k}"] for m in C])

    def verdict(a: str, b: str) -> str:
        d = diff(a, b, "override_rate")
        word = "lower" if d.max() < 0 else ("higher" if d.min() > 0 else "not consistently different")
        return f"{word} ({spread(d, '{:+.2f}')} in override rate)"
    at = out.index("") + 2            # after the truth bullet
    if has(label):
        out[at:at] = [f"- Closed loop, the ACC's own laws (profile as reference only): {label} vs generic ACC: override "
                    f"rate {verdict(label, 'generic')}; the oracle (the driver's own desired profile) vs generic: "
                    f"{verdict('oracle', 'generic')}."]
        at += 1
    if has(f"{label}_assist"):
        out[at:at] = [f"- With the overtaking assist: {label}_assist vs the assist alone (generic_assist): "
                    f"{verdict(f'{label}_assist', 'generic_assist')}; vs generic ACC: {verdict(f'{label}_assist', 'generic')}; "
                    f"oracle_assist vs generic ACC: {verdict('oracle_assist', 'generic')}. Cost of {label}_assist against the "
                    f"generic ACC: max jerk {spread(diff(f'{label}_assist', 'generic', 'max_jerk_mps3'), '{:+.2f}')} m/s³, "
                    f"minimum time headway {spread(diff(f'{label}_assist', 'generic', 'min_time_headway_s'), '{:+.2f}')} s, "
                    f"minimum TTC {spread(diff(f'{label}_assist', 'generic', 'min_ttc_s'), '{:+.1f}')} s."]
    for c in rows:
        out.append(f"| {c} | {rate(c)} | {val(c, 'pass_time_s', '{:.1f}')} | {val(c, 'max_jerk_mps3')} | "
                   f"{val(c, 'min_time_headway_s')} | {val(c, 'min_ttc_s', '{:.1f}')} | "
                   f"{sum(m[f'closed_loop/{c}/collisions'] for m in C):.0f} / "
                   f"{sum(m[f'closed_loop/{c}/limit_violations'] for m in C):.0f} |")
    return "\n".join(out)
