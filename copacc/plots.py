"""Figures of copacc (matplotlib, Agg backend): every figure is written as PNG with an SVG beside it.

Inside ``with captioned("run … · paper · seed 0"):`` every figure made gets that line as a caption,
so a figure copied out of MLflow still says which run, configuration and seed made it.

Examples
--------
>>> from copacc.plots import MODE_COLORS
>>> MODE_COLORS["override"]
'tab:red'
"""

from __future__ import annotations

import contextlib
import warnings
from collections.abc import Iterator
from contextvars import ContextVar
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
matplotlib.rcParams["svg.hashsalt"] = "copacc"      # SVG element ids from a fixed salt: same figure, same bytes
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

__all__ = ["MODE_COLORS", "captioned", "save_figure", "plot_twin_examples", "plot_context_analysis", "plot_cluster_profiles", "plot_silhouette",
           "plot_shap_importance", "plot_confusion", "plot_reconstruction", "plot_detections", "plot_intervals",
           "plot_peak_distributions"]

MODE_COLORS = {"forced_acc": "tab:gray", "manual": "tab:blue", "override": "tab:red", "accepted_acc": "tab:green"}
_ACC_STATES = ["off", "standby", "cruise", "following", "override"]


_CAPTION: ContextVar[str | None] = ContextVar("copacc_figure_caption", default=None)


@contextlib.contextmanager
def captioned(caption: str) -> Iterator[None]:
    """Caption every figure saved inside the block with ``caption`` (run, configuration, seed)."""
    token = _CAPTION.set(caption)
    try:
        yield
    finally:
        _CAPTION.reset(token)


def save_figure(fig: plt.Figure, path: Path) -> Path:
    """Write ``fig`` as ``path`` (PNG) and the same name with ``.svg``, with the active caption; close it."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    caption = _CAPTION.get()
    if caption:
        fig.text(0.005, 0.003, caption, fontsize=7, color="0.35", ha="left", va="bottom")
    with warnings.catch_warnings():      # a crowded figure keeps its default layout: not worth a warning
        warnings.filterwarnings("ignore", message="Tight layout not applied")
        fig.tight_layout(rect=(0, 0.025, 1, 1) if caption else None)
    fig.savefig(path, dpi=110)
    fig.savefig(path.with_suffix(".svg"), metadata={"Date": None})   # no timestamp: regenerated figures diff clean
    plt.close(fig)
    return path




def plot_twin_examples(logs: dict[str, dict[str, pd.DataFrame]], events: pd.DataFrame, path: Path,
                       pre_s: float = 8.0, post_s: float = 6.0) -> Path:
    """One column per example event: speed, gap, acceleration, pedal and ACC state over the overtake.

    Parameters
    ----------
    logs : dict
        ``trip -> group -> DataFrame`` of logged channels (see :func:`copacc.data.twin.logger.read_twin_parquet`).
    events : DataFrame
        Rows of ``truth/events.parquet`` to plot (one column each).
    path : Path
        PNG to write.
    """
    n = len(events)
    fig, axes = plt.subplots(5, n, figsize=(3.6 * n, 10), sharex="col", squeeze=False)
    for j, (_, ev) in enumerate(events.iterrows()):
        g = logs[ev["trip"]]
        t0, te = float(ev["t0_s"]), float(ev["t_end_s"])
        lo, hi = t0 - pre_s, te + post_s

        def win(df: pd.DataFrame) -> pd.DataFrame:
            return df[(df["t"] >= lo) & (df["t"] <= hi)]  # noqa: B023 - called in this iteration

        dyn, rad, ped, hmi = win(g["dynamics"]), win(g["radar"]), win(g["pedals"]), win(g["acc_hmi"])
        ax = axes[:, j]
        ax[0].plot(dyn["t"] - t0, dyn["speed"] * 3.6, color="k", lw=1)
        ax[0].plot(hmi["t"] - t0, np.where(hmi["acc_set_speed"] > 0, hmi["acc_set_speed"] * 3.6, np.nan),
                   color="tab:orange", lw=1, ls="--", label="ACC set speed")
        ax[1].plot(rad["t"] - t0, rad["target_distance"], ".", ms=1.5, color="tab:purple")
        ax[2].plot(dyn["t"] - t0, dyn["accel_long"], color="k", lw=0.6, alpha=0.7, label="logged (IMU)")
        prof = np.asarray(ev["desired_profile"], float)
        ax[2].plot(np.linspace(0, te - t0, len(prof)), prof, color="tab:red", lw=1.5, label="driver's desired")
        ax[3].plot(ped["t"] - t0, ped["throttle"], color="tab:blue", lw=1)
        ax[4].step(hmi["t"] - t0, hmi["acc_state"], where="post", color="tab:green", lw=1)
        for a in ax:
            a.axvspan(0, te - t0, color=MODE_COLORS.get(ev["mode"], "y"), alpha=0.08)
            a.grid(alpha=0.3)
        ax[0].set_title(f"{ev['trip']} #{ev['event']}: {ev['mode']}\nintent {ev['intent']}", fontsize=9)
        ax[4].set_xlabel("time from t0 (s)")
        if j == 0:
            ax[0].set_ylabel("speed (km/h)")
            ax[1].set_ylabel("radar distance (m)")
            ax[2].set_ylabel("long. accel (m/s²)")
            ax[3].set_ylabel("throttle (%)")
            ax[4].set_ylabel("ACC state")
            ax[2].legend(fontsize=7, loc="upper right")
            ax[0].legend(fontsize=7, loc="lower right")
        ax[4].set_yticks(range(5))
        ax[4].set_yticklabels(_ACC_STATES if j == 0 else [""] * 5, fontsize=7)
        ax[4].set_ylim(-0.5, 4.5)
    fig.suptitle("digital twin: example overtakes (shaded: active passing phase [t0, t_end])")
    return save_figure(fig, path)


def plot_context_analysis(contexts: pd.DataFrame, mode: np.ndarray, path: Path) -> Path:
    """The paper's "context_analysis" figure: speed deficit, ego speed and distance at t0,
    accepted-ACC vs shared-control override events (histograms with medians).

    Parameters
    ----------
    contexts : DataFrame
        The 11 features (columns ``speed_deficit``, ``ego_speed``, ``distance`` are used), one row per event.
    mode : array of str
        Mode of each event.
    path : Path
        PNG to write.
    """
    mode = np.asarray(mode)
    panels = [("speed_deficit", 3.6, "speed deficit to target (km/h)"), ("ego_speed", 3.6, "ego speed (km/h)"),
              ("distance", 1.0, "distance to target (m)")]
    fig, axes = plt.subplots(1, 3, figsize=(12, 3.6))
    for ax, (col, scale, label) in zip(axes, panels):
        vals = {m: contexts[col].to_numpy()[mode == m] * scale for m in ("accepted_acc", "override")}
        allv = np.concatenate([v for v in vals.values() if len(v)]) if any(len(v) for v in vals.values()) else np.zeros(1)
        bins = np.linspace(np.nanmin(allv), np.nanmax(allv) + 1e-9, 16)
        for m, v in vals.items():
            if len(v) == 0:
                continue
            ax.hist(v, bins=bins, alpha=0.5, density=True, color=MODE_COLORS[m],
                    label=f"{'accepted ACC' if m == 'accepted_acc' else 'override'} (n={len(v)})")
            ax.axvline(np.nanmedian(v), color=MODE_COLORS[m], lw=2)
        ax.set_xlabel(label)
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("density")
    axes[0].legend(fontsize=8)
    fig.suptitle("pre-manoeuvre context at t0: accepted ACC vs shared-control override (lines: medians)")
    return save_figure(fig, path)


def plot_cluster_profiles(A: np.ndarray, labels: np.ndarray, centroids: np.ndarray, path: Path) -> Path:
    """One panel per cluster: member profiles in light grey, the mean (centroid) in red."""
    K = len(centroids)
    tau = np.linspace(0, 1, A.shape[1])
    fig, axes = plt.subplots(1, K, figsize=(3.6 * K, 3.2), sharey=True, squeeze=False)
    for k, ax in enumerate(axes[0]):
        for a in A[labels == k]:
            ax.plot(tau, a, color="0.75", lw=0.6)
        ax.plot(tau, centroids[k], color="red", lw=2)
        ax.set_title(f"cluster {k} (n={int((labels == k).sum())}, peak {centroids[k].max():.2f} m/s²)", fontsize=9)
        ax.set_xlabel("normalised time of the passing phase")
        ax.grid(alpha=0.3)
    axes[0, 0].set_ylabel("longitudinal acceleration (m/s²)")
    return save_figure(fig, path)


def plot_silhouette(scores: dict[int, float], k: int, path: Path, threshold: float | None = None) -> Path:
    """Silhouette score vs K with the chosen K marked."""
    fig, ax = plt.subplots(figsize=(5, 3.2))
    ks = sorted(scores)
    ax.plot(ks, [scores[x] for x in ks], "o-", color="k")
    if k in scores:
        ax.plot([k], [scores[k]], "o", ms=12, mfc="none", mec="red", mew=2, label=f"chosen K = {k}")
        ax.legend()
    ax.set_xlabel("number of clusters K")
    ax.set_ylabel("silhouette score")
    ax.set_title("silhouette stability" + (f" (threshold {threshold})" if threshold is not None else ""))
    ax.grid(alpha=0.3)
    return save_figure(fig, path)


def plot_shap_importance(imp: pd.DataFrame, path: Path) -> Path:
    """Horizontal bars of the mean |SHAP| per feature."""
    fig, ax = plt.subplots(figsize=(5.5, 3.8))
    d = imp.sort_values("mean_abs_shap")
    ax.barh(d["feature"], d["mean_abs_shap"], color="tab:blue")
    ax.set_xlabel("mean |SHAP value| (cluster probability)")
    ax.set_title("SHAP global feature importance")
    ax.grid(alpha=0.3, axis="x")
    return save_figure(fig, path)


def plot_confusion(cm: np.ndarray, path: Path, title: str = "confusion matrix") -> Path:
    """Confusion matrix with counts."""
    fig, ax = plt.subplots(figsize=(4, 3.6))
    ax.imshow(cm, cmap="Blues")
    for i in range(cm.shape[0]):
        for j in range(cm.shape[1]):
            ax.text(j, i, int(cm[i, j]), ha="center", va="center",
                    color="white" if cm[i, j] > cm.max() / 2 else "black")
    ax.set_xlabel("predicted cluster")
    ax.set_ylabel("true cluster")
    ax.set_xticks(range(cm.shape[1]))
    ax.set_yticks(range(cm.shape[0]))
    ax.set_title(title)
    return save_figure(fig, path)


def plot_reconstruction(true: np.ndarray, curves: dict[str, np.ndarray], durations_s: np.ndarray,
                        titles: list[str], path: Path) -> Path:
    """Overlays for a few events: the true profile and each predicted curve (label -> (n, L)), in physical time."""
    n = len(true)
    styles = {"centroid": {"color": "tab:gray", "ls": "--"}, "oracle": {"color": "tab:green", "ls": ":"}}
    fig, axes = plt.subplots(1, n, figsize=(3.6 * n, 3.2), squeeze=False)
    for i, ax in enumerate(axes[0]):
        tt = np.linspace(0, durations_s[i], true.shape[1])
        ax.plot(tt, true[i], color="k", lw=1.2, label="true")
        for j, (name, c) in enumerate(curves.items()):
            ax.plot(tt, c[i], label=name, **styles.get(name, {"color": "tab:red" if len(curves) <= 2 else f"C{j}"}))
        ax.set_title(titles[i], fontsize=9)
        ax.set_xlabel("time from t0 (s)")
        ax.grid(alpha=0.3)
    axes[0, 0].set_ylabel("longitudinal acceleration (m/s²)")
    axes[0, 0].legend(fontsize=7)
    return save_figure(fig, path)


def plot_detections(t: np.ndarray, data: dict[str, np.ndarray], det: pd.DataFrame, truth: pd.DataFrame | None,
                    path: Path) -> Path:
    """A trip with its detected overtakes (red spans) and, if given, the reference ones (green lines):
    speed, lateral position (lane id x 3.5 m + offset, or nothing without a lane channel) and radar gap."""
    fig, axes = plt.subplots(3, 1, figsize=(14, 6.5), sharex=True)
    axes[0].plot(t, data["speed"] * 3.6, color="k", lw=0.6)
    axes[0].set_ylabel("speed (km/h)")
    if "lane_id" in data and "lane_offset" in data:
        axes[1].plot(t, data["lane_id"] * 3.5 + data["lane_offset"], color="tab:blue", lw=0.6)
    axes[1].set_ylabel("lateral position (m)")
    axes[2].plot(t, data["target_distance"], ".", ms=0.8, color="tab:purple")
    axes[2].set_ylabel("radar distance (m)")
    axes[2].set_xlabel("time (s)")
    for ax in axes:
        for r in det.itertuples():
            ax.axvspan(r.t0, r.t_end, color="tab:red", alpha=0.15)
        if truth is not None:
            for r in truth.itertuples():
                ax.axvline(r.t0, color="tab:green", lw=0.8)
                ax.axvline(r.t_end, color="tab:green", lw=0.8, ls="--")
        ax.grid(alpha=0.3)
    axes[0].set_title(f"detected overtakes (red: [t0, t_end], {len(det)} events)"
                      + ("; green: ground truth t0 (solid) / t_end (dashed)" if truth is not None else ""))
    return save_figure(fig, path)


def plot_intervals(table: pd.DataFrame, metric: str, reference: str, path: Path, better: str = "lower") -> Path:
    """One row per configuration: the estimate of ``metric`` with its 95 % interval (the reference in red)."""
    t = table.dropna(subset=[metric]).reset_index(drop=True)
    fig, ax = plt.subplots(figsize=(7.5, 0.38 * len(t) + 1.3))
    for i, r in t.iterrows():
        lo, hi = r.get(f"{metric} low", np.nan), r.get(f"{metric} high", np.nan)
        color = "tab:red" if r["label"] == reference else "tab:blue"
        if pd.notna(lo):
            ax.plot([lo, hi], [i, i], color=color, lw=2, alpha=0.6)
        ax.plot(r[metric], i, "o", color=color, ms=5)
    ax.set_yticks(range(len(t)), t["label"], fontsize=8)
    ax.invert_yaxis()
    ax.set_xlabel(f"{metric} ({better} is better; dot: estimate, bar: 95 % bootstrap interval over events)")
    ax.grid(axis="x", alpha=0.3)
    return save_figure(fig, path)


def plot_peak_distributions(peaks: dict[str, np.ndarray], true: np.ndarray, path: Path,
                            title: str = "peak acceleration of the predicted profiles vs the true ones") -> Path:
    """Distributions of the predicted peak accelerations per model beside the true ones (box + points)."""
    names = ["true", *peaks]
    data = [np.asarray(true, float), *(np.asarray(v, float) for v in peaks.values())]
    fig, ax = plt.subplots(figsize=(max(6.0, 0.9 * len(names) + 1.5), 3.8))
    ax.boxplot(data, showfliers=False, widths=0.5)
    rng = np.random.default_rng(0)
    for i, d in enumerate(data, start=1):
        ax.plot(i + rng.uniform(-0.15, 0.15, len(d)), d, ".", ms=2.5, alpha=0.5,
                color="k" if i == 1 else f"C{(i - 2) % 10}")
    ax.set_xticks(range(1, len(names) + 1), names, rotation=30, ha="right", fontsize=8)
    ax.set_ylabel("peak acceleration (m/s²)")
    ax.set_title(title, fontsize=9)
    ax.grid(axis="y", alpha=0.3)
    return save_figure(fig, path)
