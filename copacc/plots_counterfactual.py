"""Figures of the validation and the closed loop: the paper's box plots, its context-matched pairs, the controllers.

Examples
--------
>>> import numpy as np, pandas as pd, tempfile, pathlib
>>> g = {k: pd.DataFrame({"velocity_gained": np.arange(3.0), "peak_accel": np.ones(3), "max_jerk": np.ones(3)})
...      for k in ("baseline", "override", "predicted")}
>>> plot_distributions(g, pathlib.Path(tempfile.mkdtemp()) / "d.png").suffix
'.png'
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from copacc.plots import captioned, plt, save_figure

__all__ = ["captioned", "plot_distributions", "plot_matched_pairs", "plot_closed_loop", "GROUP_LABELS"]

GROUP_LABELS = {"baseline": "machine baseline\n(ACC, potential overrides)", "override": "actual overrides",
                "predicted": "predicted\n(on the baseline contexts)"}
_GROUP_COLORS = {"baseline": "tab:gray", "override": "tab:red", "predicted": "tab:purple"}
_UNITS = {"velocity_gained": "velocity gained (m/s)", "peak_accel": "peak acceleration (m/s²)",
          "max_jerk": "maximum jerk (m/s³)"}


def plot_distributions(groups: dict[str, pd.DataFrame], path: Path) -> Path:
    """The paper's distributional box plots: one panel per descriptor (the groups' columns), one box per group (with its n)."""
    quantities = list(next(iter(groups.values())).columns)
    fig, axes = plt.subplots(1, len(quantities), figsize=(4.2 * len(quantities), 4.2), squeeze=False)
    names = list(groups)
    for ax, q in zip(axes[0], quantities):
        data = [groups[g][q].to_numpy(float) for g in names]
        bp = ax.boxplot(data, patch_artist=True, widths=0.6)
        for patch, g in zip(bp["boxes"], names):
            patch.set_facecolor(_GROUP_COLORS.get(g, "tab:blue"))
            patch.set_alpha(0.45)
        ax.set_xticks(range(1, len(names) + 1),
                      [f"{GROUP_LABELS.get(g, g)}\nn = {len(groups[g])}" for g in names], fontsize=7)
        ax.set_title(_UNITS.get(q, q))
        ax.grid(axis="y", alpha=0.3)
    return save_figure(fig, path)


def plot_matched_pairs(es: Any, forced_rows: np.ndarray, override_rows: np.ndarray, predicted: np.ndarray,
                       predicted_durations_s: np.ndarray, distances: np.ndarray, features: Sequence[str],
                       pool_rows: np.ndarray, descriptors: Any, path: Path) -> Path:
    """The paper's three-row figure, one column per pair: (1) the two contexts on the matching features
    (z-scores over ``pool_rows``, the events the matching standardised over), (2) the ACC's, the override's and the predicted profile in physical time,
    (3) their velocity gained and maximum jerk (``descriptors(profile, duration_s)`` -> dict, the caller's:
    :func:`copacc.data.profiles.descriptors`)."""
    n = len(forced_rows)
    fig, axes = plt.subplots(3, n, figsize=(4.6 * n, 9.0), squeeze=False)
    cols = [list(es.feature_names).index(f) for f in features]
    both = es.contexts[np.asarray(pool_rows)][:, cols]
    mu, sd = np.nanmean(both, axis=0), np.nanstd(both, axis=0)
    sd = np.where(sd > 0, sd, 1.0)
    for j in range(n):
        a, b = int(forced_rows[j]), int(override_rows[j])
        ax = axes[0, j]
        x = np.arange(len(cols))
        ax.bar(x - 0.2, (es.contexts[a, cols] - mu) / sd, 0.4, color=_GROUP_COLORS["baseline"], label="forced ACC")
        ax.bar(x + 0.2, (es.contexts[b, cols] - mu) / sd, 0.4, color=_GROUP_COLORS["override"], label="override")
        ax.set_xticks(x, features, rotation=40, ha="right", fontsize=7)
        ax.set_title(f"pair {j + 1}: {es.trip[a]} #{es.event[a]} ~ {es.trip[b]} #{es.event[b]}\n"
                     f"context distance {distances[j]:.2f} (RMS z)", fontsize=8)
        ax.set_ylabel("z-score" if j == 0 else "")
        curves = {"baseline": (es.profiles[a], es.durations_s[a]), "override": (es.profiles[b], es.durations_s[b]),
                  "predicted": (predicted[j], float(predicted_durations_s[j]))}
        ax = axes[1, j]
        for g, (p, d) in curves.items():
            ax.plot(np.linspace(0, d, len(p)), p, color=_GROUP_COLORS[g], label=GROUP_LABELS[g].split("\n")[0])
        ax.set_xlabel("time from t0 (s)")
        ax.set_ylabel("acceleration (m/s²)" if j == 0 else "")
        ax.grid(alpha=0.3)
        ax = axes[2, j]
        desc = {g: descriptors(p, d) for g, (p, d) in curves.items()}
        xs = np.arange(2)
        for k, g in enumerate(curves):
            ax.bar(xs + (k - 1) * 0.27, [desc[g]["velocity_gained"], desc[g]["max_jerk"]], 0.27,
                   color=_GROUP_COLORS[g])
        ax.set_xticks(xs, ["velocity gained (m/s)", "max jerk (m/s³)"], fontsize=8)
        ax.grid(axis="y", alpha=0.3)
    axes[0, 0].legend(fontsize=7)
    axes[1, 0].legend(fontsize=7)
    return save_figure(fig, path)


def plot_closed_loop(episodes: pd.DataFrame, controllers: Sequence[str], path: Path) -> Path:
    """Per controller: override rate (with a 95 % bootstrap interval), and the distributions over
    overtakes of the time to pass, the maximum jerk and the minimum time headway."""
    fig, axes = plt.subplots(1, 4, figsize=(17, 4.2))
    rng = np.random.default_rng(0)
    rates, lo, hi = [], [], []
    for c in controllers:
        x = episodes.loc[episodes.controller == c, "overridden"].to_numpy(float)
        boot = rng.choice(x, (1000, len(x))).mean(axis=1) if len(x) else np.array([np.nan])
        rates.append(x.mean() if len(x) else np.nan)
        lo.append(np.nanquantile(boot, 0.025))
        hi.append(np.nanquantile(boot, 0.975))
    rates_a = np.array(rates)
    axes[0].bar(range(len(controllers)), rates_a, yerr=[rates_a - np.array(lo), np.array(hi) - rates_a],
                color="tab:red", alpha=0.6, capsize=4)
    axes[0].set_title("override rate (share of overtakes)")
    for ax, col, title in zip(axes[1:], ("pass_time_s", "max_jerk_mps3", "min_time_headway_s"),
                              ("time to complete the pass (s)", "maximum jerk (m/s³)", "minimum time headway (s)")):
        data = [episodes.loc[episodes.controller == c, col].dropna().to_numpy(float) for c in controllers]
        ax.boxplot(data, widths=0.6)
        ax.set_xticks(range(1, len(controllers) + 1), controllers, rotation=25, fontsize=8)
        ax.set_title(title)
        ax.grid(axis="y", alpha=0.3)
    axes[0].set_xticks(range(len(controllers)), controllers, rotation=25, fontsize=8)
    axes[0].grid(axis="y", alpha=0.3)
    return save_figure(fig, path)
