"""How well a segmentation explains each sensor group, and whether the selection agrees.

The thesis chose sensor groups by hand (thesis 4.3): the groups whose clusters carry the task.
Without labels, a segmentation can still say which groups it explains. A group that the states
explain as well as the best explained group belongs to the skill; a group they hardly explain
does not. A good candidate selects exactly the groups its own segmentation explains (the
search passes its RCA clusters, evoskill.fitness.selection_gains), and that segmentation
explains more than the groups it was fitted on: a skill shows in several groups at once.
"""

from __future__ import annotations

import numpy as np
from scipy import sparse

from ._checks import check_states

#: Variance floor of the state-conditional Gaussians (features are z-scored: variance 1).
VARIANCE_FLOOR = 1e-3


def group_gains(states, X, groups: dict[str, slice | list[int]]) -> dict[str, float]:
    """Per group, the log-likelihood gain of state-conditional Gaussians over one Gaussian.

    For the columns ``d`` of a group, with state frequencies ``pi_q`` and maximum-likelihood
    variances ``s2_d`` (all samples) and ``s2_qd`` (samples of state q), the in-sample gain of
    diagonal Gaussians per sample and per dimension is

        G = 1 / (2 |g|) * sum_d [ log s2_d - sum_q pi_q log s2_qd ]      (nats, >= 0)

    the mean log variance reduction: 0 when the states say nothing about the group's values.
    Variances are floored at ``VARIANCE_FLOOR``.
    """
    states = check_states(states)
    X = np.asarray(X, dtype=float)
    if X.ndim != 2 or X.shape[0] != states.size:
        raise ValueError(f"X must have shape ({states.size}, n_features), got {X.shape}")
    labels, index = np.unique(states, return_inverse=True)
    one_hot = sparse.csr_array((np.ones(states.size), index, np.arange(states.size + 1)),
                               shape=(states.size, labels.size))
    counts = np.bincount(index, minlength=labels.size).astype(float)
    means = (one_hot.T @ X) / counts[:, None]
    variances = (one_hot.T @ X**2) / counts[:, None] - means**2
    log_within = (counts / states.size) @ np.log(np.maximum(variances, VARIANCE_FLOOR))
    log_total = np.log(np.maximum(X.var(axis=0), VARIANCE_FLOOR))
    per_column = 0.5 * np.maximum(log_total - log_within, 0.0)
    return {name: float(per_column[columns].mean()) for name, columns in groups.items()}


def selection_coherence(gains: dict[str, float], selected) -> float:
    """Does the selection hold exactly the groups the segmentation explains?  In [0, 1].

    With ``r_g = G_g / max_h G_h`` (each group's gain relative to the best explained group),

        coherence = min( min_{g selected} r_g ,  min_{g left out} (1 - r_g) )

    1 when every selected group is explained as well as the best and the left-out groups not
    at all; low when a selected group is a passenger the segmentation does not explain, or
    when a left-out group is explained nearly as well as the selected ones (it belongs to the
    skill).
    """
    selected = _known(gains, selected)
    best = max(gains.values())
    if not best > 0:
        return 0.0
    ratios = {name: min(max(gain / best, 0.0), 1.0) for name, gain in gains.items()}
    return float(min(ratios[name] if name in selected else 1.0 - ratios[name] for name in ratios))


def selection_support(gains: dict[str, float], cross_shares: dict[str, float], selected) -> float:
    """How much beyond itself the selection's segmentation explains.  In [1/2, 1).

    A skill shows in several sensor groups at once; an unrelated signal explains its own group
    and nothing else. With ``r_g = min(G_g / max_{h selected} G_h, 1)`` for a left-out group and
    ``s_g`` in [0, 1] for a selected one, the share of its gain that the other selected groups'
    clusters keep (``cross_shares``, evoskill.fitness.cross_explained; none for one group),

        t = sum_{g left out} r_g + sum_{g selected} s_g,        support = (1 + t) / (2 + t)

    A group never explains itself here, so a passenger adds nothing. 1/2 when the selected
    groups are not explained at all.
    """
    selected = _known(gains, selected)
    best = max(gains[name] for name in selected)
    if not best > 0:
        return 0.5
    t = sum(min(max(gain / best, 0.0), 1.0) for name, gain in gains.items() if name not in selected)
    t += sum(min(max(cross_shares.get(name, 0.0), 0.0), 1.0) for name in selected)
    return float((1 + t) / (2 + t))


def _known(gains: dict[str, float], selected) -> set[str]:
    selected = set(selected)
    unknown = selected - set(gains)
    if unknown:
        raise ValueError(f"selected groups {sorted(unknown)} have no gain")
    return selected
