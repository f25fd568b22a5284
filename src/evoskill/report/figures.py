"""The report's figures, each rendered with matplotlib (Agg) to PNG bytes."""

from __future__ import annotations

import io
from collections.abc import Sequence

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402  (after choosing the backend)
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
from matplotlib.ticker import MaxNLocator  # noqa: E402

DPI = 90


def _png(fig) -> bytes:
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=DPI, bbox_inches="tight")
    plt.close(fig)
    return buffer.getvalue()


def qs_diagram(title: str, t: np.ndarray, states: np.ndarray, state_names: Sequence[str],
               labels: np.ndarray | None) -> bytes:
    """Thesis Fig. 2.6: the QS id of each sample over time; the reference labels underneath."""
    rows = 2 if labels is not None else 1
    fig, axes = plt.subplots(rows, 1, figsize=(9, 2.4 if labels is None else 3.0), sharex=True, squeeze=False,
                             gridspec_kw={"height_ratios": [4, 1][:rows]})
    top = axes[0, 0]
    top.step(t, states, where="post", color="black", linewidth=1)
    top.set_yticks(range(len(state_names)), state_names)
    top.set_ylim(-0.5, len(state_names) - 0.5)
    top.set_title(title, fontsize=10)
    top.set_ylabel("QS")
    if labels is not None:
        band = axes[1, 0]
        values, codes = np.unique(labels, return_inverse=True)
        band.pcolormesh(np.append(t, t[-1] + 1), [0, 1], codes[None, :], cmap="tab10", vmin=0, vmax=9, shading="flat")
        band.set_yticks([0.5], ["labels"])
        for value, code in zip(values, range(len(values))):
            band.plot([], [], color=plt.get_cmap("tab10")(code), linewidth=6, label=str(value))
        band.legend(loc="upper left", bbox_to_anchor=(1.0, 1.3), fontsize=8, title="label", title_fontsize=8, frameon=False)
    axes[-1, 0].set_xlabel("sample")
    return _png(fig)


def transition_heatmap(transmat: np.ndarray, names: Sequence[str]) -> bytes:
    """Thesis Fig. 4.11: the HMM's transition matrix, black = 0 and white = 1."""
    n = len(transmat)
    fig, ax = plt.subplots(figsize=(1.2 + 0.55 * n, 0.9 + 0.5 * n))
    image = ax.imshow(transmat, cmap="gray", vmin=0.0, vmax=1.0)
    ax.set_xticks(range(n), names)
    ax.set_yticks(range(n), names)
    ax.set_xlabel("to")
    ax.set_ylabel("from")
    if n <= 12:
        for (i, j), p in np.ndenumerate(transmat):
            ax.text(j, i, f"{p:.2f}", ha="center", va="center", fontsize=7, color="black" if p > 0.5 else "white")
    fig.colorbar(image, ax=ax, fraction=0.046)
    return _png(fig)


def fitness_curve(generations: pd.DataFrame) -> bytes:
    fig, ax = plt.subplots(figsize=(6, 3))
    ax.plot(generations["generation"], generations["best_fitness"], marker="o", label="best")
    ax.plot(generations["generation"], generations["mean_fitness"], marker=".", label="mean")
    ax.set_xlabel("generation")
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_ylabel("fitness")
    ax.legend()
    ax.grid(alpha=0.3)
    return _png(fig)


def pareto_front(front: pd.DataFrame, objectives: Sequence[str], best_key: str | None) -> bytes:
    """Parallel coordinates: one line per non-dominated candidate across the objectives."""
    fig, ax = plt.subplots(figsize=(1.5 + 1.2 * len(objectives), 3.4))
    values = front[list(objectives)].to_numpy(dtype=float)
    ax.plot(range(len(objectives)), values.T, color="tab:blue", alpha=0.5, linewidth=1)
    best = front["key"] == best_key
    if best.any():
        ax.plot(range(len(objectives)), values[best.to_numpy()][0], color="tab:red", linewidth=2.5, label="exported")
        ax.legend()
    ax.set_xticks(range(len(objectives)), objectives, rotation=30, ha="right")
    ax.set_ylabel("metric")
    ax.set_title(f"{len(front)} non-dominated candidates", fontsize=10)
    ax.grid(alpha=0.3)
    return _png(fig)


def davies_bouldin_curve(n_clusters: np.ndarray, values: np.ndarray, n_states: int) -> bytes:
    fig, ax = plt.subplots(figsize=(6, 3))
    ax.plot(n_clusters, values, marker="o")
    ax.axvline(n_states, color="tab:red", linestyle="--", label=f"automaton: {n_states} states")
    ax.set_xlabel("clusters (FCM)")
    ax.set_ylabel("Davies-Bouldin (lower is better)")
    ax.legend()
    ax.grid(alpha=0.3)
    return _png(fig)
