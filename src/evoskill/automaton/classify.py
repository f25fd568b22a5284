"""Which automaton explains each recording (thesis 3.1.7 (1), Table 4.5), with rejection.

Every automaton scores each recording by its per-sample log-likelihood (log-likelihood / length)
under its own preprocessing, against its calibrated threshold (``classification.threshold``);
the decision rule is :func:`evoskill.hmm.choose`: the automaton whose threshold the recording
exceeds by the most, or "rejected".
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pandas as pd

from evoskill.data import Dataset, Recording
from evoskill.errors import AutomatonError
from evoskill.hmm import choose, per_sample_loglik

from .decode import features_of

REJECTED = "rejected"


def classify(automata: Sequence, names: Sequence[str], data: Dataset | Sequence[Recording]) -> pd.DataFrame:
    """One row per recording: ``recording``, ``explained_by`` (a name or "rejected"), and the
    per-sample log-likelihood under each automaton (a column per name)."""
    scores, keys = [], None
    for automaton, name in zip(automata, names, strict=True):
        if automaton.preprocessor.average_repetitions:
            raise AutomatonError(f"automaton '{name}' averages repetitions; it cannot score single recordings")
        features = features_of(automaton, data)
        keys = features.keys
        scores.append(per_sample_loglik(automaton.model, features.X, features.lengths))
    scores = np.column_stack(scores)
    best = choose(scores, [a.classification["threshold"] for a in automata])
    chosen = np.where(best >= 0, np.asarray(names, dtype=object)[best], REJECTED)
    table = pd.DataFrame({"recording": keys, "explained_by": chosen})
    return pd.concat([table, pd.DataFrame(scores, columns=list(names))], axis=1)
