"""Graphviz DOT text of an automaton.

One node per hidden position of the HMM, named after the emission state it uses (they coincide
except for tied topologies such as ``symmetric``), with its self-transition probability. An edge
i -> j (i != j) carries ``a_ij / (1 - a_ii)``, the probability of going to j *when leaving* i,
and is drawn when that is at least ``threshold``: self-transitions dominate a sampled HMM, so the
raw off-diagonal entries say little. Edges between consecutive states of the typical visit order
are highlighted, and so are the states on it; transit states (``Automaton.transits``) are dashed.
"""

from __future__ import annotations

import json

import numpy as np

DEFAULT_THRESHOLD = 0.1
HIGHLIGHT = "#d62728"


def leave_probabilities(transmat: np.ndarray) -> np.ndarray:
    """``a_ij / (1 - a_ii)`` off the diagonal, 0 on it (and in rows that never leave)."""
    off = transmat * (1.0 - np.eye(len(transmat)))
    totals = off.sum(axis=1, keepdims=True)
    return np.divide(off, totals, out=np.zeros_like(off), where=totals > 0)


def to_dot(automaton, threshold: float = DEFAULT_THRESHOLD) -> str:
    if not 0.0 <= threshold <= 1.0:
        raise ValueError(f"threshold must lie in [0, 1], got {threshold!r}")
    model = automaton.model
    emission_of = model.topology_.emission_of
    typical = list(automaton.typical_visits)
    on_path = set(zip(typical[:-1], typical[1:]))
    lines = [
        f"digraph {_quote(automaton.name)} {{",
        "  rankdir=LR;",
        '  node [shape=circle, fontname="Helvetica"];',
        '  edge [fontname="Helvetica", fontsize=10];',
    ]
    transits = set(automaton.transits)
    for h, state in enumerate(emission_of):
        kind = "\ntransit" if state in transits else ""
        label = f"{automaton.state_names[state]}{kind}\nstay {model.transmat_[h, h]:.3f}"
        style = f', color="{HIGHLIGHT}", penwidth=2' if state in typical else ""
        style += ", style=dashed" if state in transits else ""
        start = ", peripheries=2" if model.startprob_[h] >= threshold else ""
        lines.append(f"  h{h} [label={_quote(label)}{style}{start}];")
    leave = leave_probabilities(model.transmat_)
    for i, j in zip(*np.nonzero(leave >= max(threshold, np.finfo(float).tiny))):
        style = f', color="{HIGHLIGHT}", penwidth=2.5' if (emission_of[i], emission_of[j]) in on_path else ""
        lines.append(f'  h{i} -> h{j} [label="{leave[i, j]:.2f}"{style}];')
    lines.append("}")
    return "\n".join(lines) + "\n"


def _quote(text: str) -> str:
    # JSON string syntax is DOT's quoted-ID syntax for the characters that matter (", \, newline).
    return json.dumps(text, ensure_ascii=False)
