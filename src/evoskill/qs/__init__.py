"""QS engine: qualitative-state sequences and the metrics that score them (thesis 2.1.5, 4.4, 4.5).

Knows nothing of genomes, runs or models: it takes memberships, posteriors and state arrays.
"""

from .explained import group_gains, selection_coherence, selection_support
from .metrics import (FLOOR, QSMetrics, combine, common_start, consistency, degenerate_reason,
                      determinacy, distinctness, edit_distance, likelihood_gain_score, n_visited,
                      occupancy, recording_independence, symmetry, transition_sparsity)
from .sequences import (collapse, dwell_times, filter_short_runs, harden_memberships,
                        harden_posteriors, runs, split, transition_matrix, transition_points)

__all__ = [
    "FLOOR", "QSMetrics", "collapse", "combine", "common_start", "consistency",
    "degenerate_reason", "determinacy", "distinctness", "dwell_times", "edit_distance",
    "filter_short_runs", "group_gains",
    "harden_memberships", "harden_posteriors", "likelihood_gain_score", "n_visited",
    "occupancy", "recording_independence", "runs", "selection_coherence", "selection_support",
    "split", "symmetry",
    "transition_matrix", "transition_points", "transition_sparsity",
]
