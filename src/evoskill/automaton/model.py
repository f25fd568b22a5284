"""The exported QS automaton: what a search found, in a form that decodes new recordings."""

from __future__ import annotations

import functools
import os
from collections.abc import Sequence
from dataclasses import asdict, dataclass

import numpy as np

from evoskill import __version__, fitness, qs
from evoskill.atomic import write_atomic
from evoskill.data import Dataset, Recording
from evoskill.errors import AutomatonError
from evoskill.fitness import Candidate, Settings
from evoskill.hmm import GaussianHMM, calibrate_threshold
from evoskill.preprocess import Preprocessor

from . import decode as decoding
from . import dot, schema
from .agreement import Agreement, agreement

# Rejection rule of `classify` (evoskill.hmm.calibrate_threshold): accept a recording whose
# per-sample log-likelihood is at most this many nats below the worst training recording's.
REJECT_QUANTILE, REJECT_MARGIN = 0.0, 1.0


@dataclass(frozen=True, eq=False)
class Automaton:
    """Groups, fitted preprocessing, HMM, state names, training QS sequences, score, provenance.

    State ids are the HMM's emission states ``0 .. n_states-1``; ``state_names[i]`` names state i.
    ``sequences`` maps each training sequence (recording name, or "location L" after averaging)
    to its QS sequence of state ids.
    """

    name: str
    candidate: Candidate
    groups: dict[str, tuple[str, ...]]
    preprocessor: Preprocessor
    rate_hz: tuple[float, ...]  # sampling rates of the training recordings (empty if unknown)
    model: GaussianHMM
    state_names: tuple[str, ...]
    level: float  # QS indeterminacy thresholds of evoskill.qs.harden_posteriors
    margin: float
    min_dwell: int  # samples; visits read shorter runs as part of their neighbours (the scorer's rule)
    typical_visits: tuple[int, ...]  # the medoid visit sequence of the training recordings
    classification: dict  # threshold (nats per sample), quantile, margin
    dataset: str
    sequences: dict[str, np.ndarray]
    fitness: float
    metrics: dict[str, float]
    n_clusters: int
    failure: str | None
    settings: dict
    provenance: dict

    @property
    def n_states(self) -> int:
        return self.model.n_states

    @functools.cached_property
    def transits(self) -> tuple[int, ...]:
        """Emission states that hold the way between two others in the training sequences, not
        a state the skill dwells in (``fitness.transits``; computed from the stored model and
        sequences, so files of any version have them)."""
        return fitness.transits(list(self.sequences.values()), *fitness.state_moments(self.model),
                                self.min_dwell)

    @property
    def n_qualitative_states(self) -> int:
        """The states the skill dwells in: the emission states less the transits."""
        return self.n_states - len(self.transits)

    def states_summary(self) -> str:
        """The state count in words, e.g. "6 qualitative states (8 fitted; S3 and S7 are
        transits)"."""
        counted = f"{self.n_qualitative_states} qualitative state" + ("" if self.n_qualitative_states == 1 else "s")
        if not self.transits:
            return counted
        names = [self.state_names[s] for s in self.transits]
        listed = names[0] if len(names) == 1 else ", ".join(names[:-1]) + " and " + names[-1]
        verb = "is a transit" if len(names) == 1 else "are transits"
        return f"{counted} ({self.n_states} fitted; {listed} {verb})"

    def save(self, path: str | os.PathLike) -> None:
        """Write the JSON document (docs/automaton.md) atomically."""
        write_atomic(path, schema.dumps(self))

    @classmethod
    def load(cls, path: str | os.PathLike) -> Automaton:
        """Read and validate an automaton file; AutomatonError on anything unexpected."""
        doc = schema.read_document(path)
        return cls(**schema.fields_from_document(doc, str(path)))

    def to_dot(self, threshold: float = dot.DEFAULT_THRESHOLD) -> str:
        return dot.to_dot(self, threshold)

    def decode(self, data: Dataset | Sequence[Recording]) -> decoding.Decoding:
        return decoding.decode(self, data)

    def evaluate(self, data: Dataset | Sequence[Recording], tolerance: int | None = None) -> Agreement:
        """Agreement of the decoded QS sequences with the recordings' reference labels
        (evoskill.automaton.agreement); ``tolerance`` in samples defaults to ``min_dwell``."""
        unlabelled = [r.name for r in decoding.recordings_of(data) if r.labels is None]
        if unlabelled:
            raise AutomatonError(
                f"recording '{unlabelled[0]}' has no reference labels (the dataset's label column); "
                "evaluate compares the QS sequences with them"
            )
        if self.preprocessor.average_repetitions:
            raise AutomatonError(f"automaton '{self.name}' averages repetitions; its sequences have no labels")
        decoded = self.decode(data)
        tolerance = self.min_dwell if tolerance is None else tolerance
        return agreement(decoded.states, decoded.labels, decoded.t, tolerance, self.n_states)


def build(candidate: Candidate, dataset: Dataset, settings: Settings, provenance: dict | None = None) -> Automaton:
    """Fit ``candidate`` on ``dataset`` exactly as the search scored it, and package the result.

    ``provenance`` (search_sha256, seed, run, ...) is stored as given, with the evoskill and
    numpy versions and the dataset name added.
    """
    try:
        seg = fitness.segment(candidate, dataset, settings)
    except fitness.Degenerate as reason:
        raise AutomatonError(f"candidate {candidate.key()} gives no automaton: {reason}") from None
    score = fitness.score_segmentation(seg, candidate, dataset, settings)
    lengths = seg.features.lengths
    states = qs.split(seg.states, lengths)
    min_dwell = fitness.min_dwell_samples(dataset, settings)
    provenance = {**(provenance or {}), "dataset": dataset.name, "evoskill": __version__, "numpy": np.__version__}
    return Automaton(
        name=str(provenance.get("run") or candidate.key()),
        candidate=candidate,
        groups={g: tuple(dataset.groups[g]) for g in candidate.groups},
        preprocessor=seg.pipeline,
        rate_hz=tuple(sorted({r.rate_hz for r in dataset.recordings if r.rate_hz})),
        model=seg.model,
        state_names=tuple(f"S{i + 1}" for i in range(seg.model.n_states)),
        level=settings.level,
        margin=settings.margin,
        min_dwell=min_dwell,
        typical_visits=tuple(int(s) for s in medoid_visits(states, min_dwell)),
        classification={
            "threshold": calibrate_threshold(seg.model, seg.features.X, lengths, quantile=REJECT_QUANTILE, margin=REJECT_MARGIN),
            "quantile": REJECT_QUANTILE,
            "margin": REJECT_MARGIN,
        },
        dataset=dataset.name,
        sequences=dict(zip(seg.features.keys, states)),
        fitness=float(score.fitness),
        metrics={k: float(v) for k, v in score.metrics.items()},
        n_clusters=int(seg.rca.n_clusters_),
        failure=score.failure,
        settings=asdict(settings),
        provenance=provenance,
    )


def medoid_visits(sequences: list[np.ndarray], min_dwell: int) -> np.ndarray:
    """The typical visit order: among the visit sequences (runs shorter than ``min_dwell``
    absorbed), the one with the least total edit distance to the others (first on ties)."""
    visits = [qs.collapse(qs.filter_short_runs(s, min_dwell)) for s in sequences]
    totals = [sum(qs.edit_distance(v, w) for w in visits) for v in visits]
    return visits[int(np.argmin(totals))]
