"""The report's figures, each rendered with matplotlib (Agg) to PNG bytes."""

from __future__ import annotations

import io
from collections.abc import Sequence

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402  (after choosing the backend)
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
from matplotlib.patches import Circle, FancyArrowPatch  # noqa: E402
from matplotlib.ticker import MaxNLocator  # noqa: E402

DPI = 90
HIGHLIGHT = "#d62728"  # the DOT output's colour of the typical visit order
BEND = 0.15  # the automaton graph's arcs: how far they bow, relative to their length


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
    """Log scale: the index spans orders of magnitude (near 0 to thousands for one count)."""
    fig, ax = plt.subplots(figsize=(6, 3))
    ax.plot(n_clusters, values, marker="o")
    ax.set_yscale("log")
    ax.axvline(n_states, color="tab:red", linestyle="--", label=f"automaton: {n_states} states")
    ax.set_xlabel("clusters (FCM)")
    ax.set_ylabel("Davies-Bouldin (lower is better)")
    ax.legend()
    ax.grid(alpha=0.3)
    return _png(fig)


def automaton_graph(names: Sequence[str], stay: np.ndarray, leave: np.ndarray, starts: np.ndarray,
                    highlighted: set[int], highlighted_edges: set[tuple[int, int]], threshold: float) -> bytes:
    """The automaton without Graphviz: the nodes clockwise on a circle in their order, an arrow
    i -> j where ``leave[i, j]`` (the probability of j when leaving i) reaches ``threshold``.

    As the DOT output: ``stay`` in each node, highlighted nodes and edges in red, a double
    border on the start nodes.
    """
    n = len(names)
    angles = np.pi / 2 - 2 * np.pi * np.arange(n) / n
    xy = np.column_stack([np.cos(angles), np.sin(angles)])
    radius = min(0.2, 0.55 * np.sin(np.pi / n))  # room for an arrow between neighbours on the circle
    font = 8 if n <= 8 else 7
    size, limit = 7.0, 1.3  # inches, data units either side of the centre
    shrink = radius * size * 72 / (2 * limit)  # the radius in points: arrows end at the border
    fig, ax = plt.subplots(figsize=(size, size))
    for i, j in zip(*np.nonzero(leave >= max(threshold, np.finfo(float).tiny))):
        red = (i, j) in highlighted_edges
        ax.add_patch(FancyArrowPatch(
            xy[i], xy[j], connectionstyle=f"arc3,rad={BEND}", arrowstyle="-|>", mutation_scale=14,
            shrinkA=shrink, shrinkB=shrink + 2, linewidth=2.0 if red else 1.0,
            color=HIGHLIGHT if red else "0.35", zorder=1,
        ))
        # beside the arc's middle (the chord's middle moved by BEND / 2 of the chord), on its outer side
        normal = np.array([xy[j][1] - xy[i][1], xy[i][0] - xy[j][0]])
        middle = (xy[i] + xy[j]) / 2 + BEND / 2 * normal + 0.07 * normal / np.linalg.norm(normal)
        ax.text(*middle, f"{leave[i, j]:.2f}", fontsize=font, ha="center", va="center", zorder=3,
                color=HIGHLIGHT if red else "0.2", bbox={"boxstyle": "round,pad=0.1", "fc": "white", "ec": "none"})
    for h in range(n):
        color = HIGHLIGHT if h in highlighted else "black"
        ax.add_patch(Circle(xy[h], radius, fc="white", ec=color, linewidth=2 if h in highlighted else 1, zorder=2))
        if starts[h]:
            ax.add_patch(Circle(xy[h], radius * 1.12, fc="none", ec=color, linewidth=1, zorder=2))
        ax.text(*xy[h], f"{names[h]}\nstay {stay[h]:.3f}", ha="center", va="center", fontsize=font, zorder=3)
    ax.set_xlim(-limit, limit)
    ax.set_ylim(-limit, limit)
    ax.set_aspect("equal")
    ax.axis("off")
    return _png(fig)


def group_gains(groups: Sequence[str], gains: Sequence[float], selected: Sequence[bool]) -> bytes:
    """One bar per reference group: how well the chosen candidate's clusters explain it; selected ones filled."""
    fig, ax = plt.subplots(figsize=(1.5 + 0.6 * len(groups), 3))
    colors = ["tab:blue" if s else "white" for s in selected]
    ax.bar(range(len(groups)), gains, color=colors, edgecolor="tab:blue")
    ax.set_xticks(range(len(groups)), groups)
    ax.set_ylabel("group gain (nats)")
    ax.set_title("filled: selected", fontsize=9)
    ax.grid(alpha=0.3, axis="y")
    return _png(fig)


def state_curve(states: Sequence[int], fitness: Sequence[float], chosen: int | None) -> bytes:
    """The best fitness per fitted state count for the chosen groups."""
    fig, ax = plt.subplots(figsize=(6, 3))
    ax.plot(states, fitness, marker="o")
    if chosen is not None:
        ax.axvline(chosen, color="tab:red", linestyle="--", label=f"chosen: {chosen} states")
        ax.legend()
    ax.set_xlabel("states (fitted)")
    ax.set_xlim(min(states) - 1, max(states) + 1)
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_ylabel("best fitness")
    ax.grid(alpha=0.3)
    return _png(fig)
