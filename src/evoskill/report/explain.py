"""Why a run chose its candidate: what `evoskill explain` prints and the report shows.

- Contributions: the fitness is the weighted geometric mean of the metrics
  (evoskill.qs.combine), so ``log fitness = sum_i w_i log m_i / sum w``. Each metric's term
  ``w_i log m_i / sum w`` (<= 0) is what it costs, and ``factor = exp(term)``: the fitness
  is the product of the factors, and it would be ``fitness / factor`` were that metric 1.
- Group gains (evoskill.fitness.selection_gains): how well the chosen candidate's RCA
  clusters explain each reference group, its ratio to the best explained group, and whether
  it is selected. The selection coherence is the smallest of the ratios of the selected
  groups and of ``1 - ratio`` of the left-out ones; the group that sets it is marked
  ``binding``.
- Runners-up: the best evaluated candidates that differ from the chosen one by one group
  or one gene (evoskill.candidate.GENES: the state count, the topology, RCA's drop rule,
  the covariance), and the metric that fell the most (in log terms) for each.
- The state-count curve: the best fitness of each fitted state count among the evaluations
  with the chosen groups.

Only evaluations the run already made are read (all of evaluations.csv, as the report does);
the gains need the chosen candidate's RCA clusters, fitted anew (seeded as in the search, so
they are the clusters its score read; no HMM is fitted).
"""

from __future__ import annotations

import math
import os
from dataclasses import asdict, dataclass, fields, replace
from pathlib import Path

from evoskill import fitness, qs
from evoskill.data import Dataset, load_dataset
from evoskill.candidate import GENES, Candidate
from evoskill.errors import EvoskillError
from evoskill.feature_cache import cache_for
from evoskill.fitness import Score, Settings

RUNNERS_UP_PER_CHANGE = 3
CHANGES = ("group", *(g.column for g in GENES))


@dataclass(frozen=True)
class Contribution:
    metric: str
    value: float
    weight: float
    term: float  # weight * log(max(value, FLOOR)) / sum of weights; the terms add up to log(fitness)
    factor: float  # exp(term): the fitness is the product of the factors


@dataclass(frozen=True)
class GroupGain:
    group: str
    gain: float  # nats per sample and dimension (evoskill.qs.group_gains)
    ratio: float  # gain / the largest gain, in [0, 1]
    selected: bool
    binding: bool  # this group sets the selection coherence


@dataclass(frozen=True)
class RunnerUp:
    key: str
    change: str  # "group" or the gene's column: "states", "topology", "drop_threshold", "drop_mode", "covariance"
    detail: str  # "+AF", "-T", "6 -> 5", "symmetric -> ergodic", "diag -> full"
    fitness: float
    failure: str | None
    fell: str | None  # the metric whose log term fell the most; None for a failed candidate
    chosen_value: float | None  # that metric for the chosen candidate ...
    value: float | None  # ... and for the runner-up


@dataclass(frozen=True)
class StatePoint:
    states: int  # states of the fitted HMM
    fitness: float  # the best fitness with this many states and the chosen groups
    key: str  # the candidate that reached it
    chosen: bool


@dataclass(frozen=True)
class Explanation:
    source: str
    key: str
    groups: tuple[str, ...]
    n_states: int | str
    fitted_states: int | None
    topology: str
    fitness: float
    contributions: tuple[Contribution, ...]
    gains: tuple[GroupGain, ...]
    selection_coherence: float
    runners_up: tuple[RunnerUp, ...]
    state_curve: tuple[StatePoint, ...]
    evaluations: int  # full evaluations of the run read for the runners-up and the curve

    def as_dict(self) -> dict:
        return asdict(self)


# -- what is explained ----------------------------------------------------------------------
def explain(target: str | os.PathLike, dataset: str | os.PathLike | Dataset | None = None) -> Explanation:
    """Explain a run folder's best candidate, or an automaton file's (in a run folder's best/,
    its run gives the runners-up and the curve). ``dataset`` replaces the run's dataset."""
    from evoskill.search.store import RunFolder

    path = Path(target)
    automaton, folder = None, None
    if path.is_dir():
        folder = RunFolder(path)
        exported = folder.best_dir / "automaton.json"
        automaton = _load_automaton(exported) if exported.exists() else None
    else:
        automaton = _load_automaton(path)
        if (path.parent.parent / "run.json").exists():
            folder = RunFolder(path.parent.parent)
    # a pruned candidate (evoskill.search.fidelity) has no full score: neither a runner-up nor a curve point
    scores = [] if folder is None else [
        e.score for _, e in folder.read_evaluations(folder.checkpoint()[0]["evaluations"]) if e.full
    ]
    chosen = _chosen(folder, automaton, scores)
    settings = folder.spec().settings() if folder is not None else _settings(automaton.settings)
    data = _dataset(dataset, folder)
    gains = _selection_gains(chosen.candidate, data, settings)
    return Explanation(
        source=str(path), key=chosen.candidate.key(), groups=chosen.candidate.groups,
        n_states=chosen.candidate.n_states, fitted_states=chosen.n_states, topology=chosen.candidate.topology,
        fitness=chosen.fitness, contributions=contributions(chosen.metrics, settings.weights),
        gains=group_gains(gains, chosen.candidate.groups),
        selection_coherence=qs.selection_coherence(gains, chosen.candidate.groups),
        runners_up=runners_up(chosen, scores, settings.weights), state_curve=state_curve(chosen, scores),
        evaluations=len(scores),
    )


def _load_automaton(path: Path):
    from evoskill.automaton import Automaton

    return Automaton.load(path)


def _chosen(folder, automaton, scores: list[Score]) -> Score:
    if automaton is not None:
        return Score(automaton.candidate, automaton.fitness, automaton.metrics, automaton.n_states,
                     automaton.n_clusters, 0.0, automaton.failure)
    best = folder.best_score()
    if best is None:
        raise EvoskillError(f"{folder.path} has no scored candidate yet: nothing to explain")
    return best


def _settings(values: dict) -> Settings:
    known = {f.name for f in fields(Settings)}
    settings = Settings(**{k: v for k, v in values.items() if k in known})
    groups = settings.reference_groups
    return replace(settings, reference_groups=None if groups is None else tuple(groups))


def _dataset(dataset, folder) -> Dataset:
    if isinstance(dataset, Dataset):
        return dataset
    if folder is not None:
        return folder.dataset(dataset)  # checked against the run's fingerprint
    if dataset is None:
        raise EvoskillError("this automaton is not in a run folder: name its training dataset with --dataset")
    return load_dataset(dataset)


def _selection_gains(candidate: Candidate, dataset: Dataset, settings: Settings) -> dict[str, float]:
    """The group gains the candidate's selection coherence read (its RCA clusters)."""
    features, _ = cache_for(dataset, settings.preprocess).features(candidate.groups)
    rca = fitness.fit_rca(candidate, features.X, settings)
    return fitness.selection_gains(rca, features, candidate, dataset, settings)


# -- the parts ------------------------------------------------------------------------------
def contributions(metrics: dict[str, float], weights: dict[str, float]) -> tuple[Contribution, ...]:
    """Each weighted metric's share of log(fitness), most costly first."""
    used = {m: float(w) for m, w in weights.items() if w > 0 and m in metrics}
    total = sum(used.values())
    parts = []
    for metric, weight in used.items():
        term = weight * math.log(max(metrics[metric], qs.FLOOR)) / total
        parts.append(Contribution(metric, metrics[metric], weight, term, math.exp(term)))
    return tuple(sorted(parts, key=lambda c: c.term))


def group_gains(gains: dict[str, float], selected) -> tuple[GroupGain, ...]:
    """Every reference group's gain and ratio, largest gain first; the binding group marked."""
    best = max(gains.values())
    ratios = {g: min(max(v / best, 0.0), 1.0) if best > 0 else 0.0 for g, v in gains.items()}
    terms = {g: ratios[g] if g in selected else 1.0 - ratios[g] for g in gains}
    binding = min(terms, key=terms.get)
    return tuple(
        GroupGain(g, gains[g], ratios[g], g in selected, g == binding)
        for g in sorted(gains, key=lambda g: -gains[g])
    )


def change(chosen: Candidate, other: Candidate) -> tuple[str, str] | None:
    """(kind, detail) if ``other`` differs from ``chosen`` by one group or by one gene of
    evoskill.candidate.GENES alone (kind "group" or the gene's column: "states", "topology",
    "drop_threshold", "drop_mode", "covariance"); None otherwise."""
    if chosen == other:
        return None
    a, b = set(chosen.groups), set(other.groups)
    genes = [g for g in GENES if getattr(chosen, g.name) != getattr(other, g.name)]
    if not genes and len(a ^ b) == 1:
        (group,) = a ^ b
        return "group", ("+" if group in b else "-") + group
    if a != b or len(genes) != 1:
        return None
    (gene,) = genes
    return gene.column, f"{gene.text(getattr(chosen, gene.name))} -> {gene.text(getattr(other, gene.name))}"


def runners_up(chosen: Score, scores: list[Score], weights: dict[str, float]) -> tuple[RunnerUp, ...]:
    """The best few neighbours of each kind of change, best first, with the metric that fell."""
    found = {kind: [] for kind in CHANGES}
    for score in sorted(_unique(scores), key=lambda s: (not s.ok, -s.fitness, s.candidate.key())):
        differs = change(chosen.candidate, score.candidate)
        if differs is None or len(found[differs[0]]) == RUNNERS_UP_PER_CHANGE:
            continue
        fell = _fell(chosen.metrics, score.metrics, weights) if score.ok else None
        found[differs[0]].append(RunnerUp(
            score.candidate.key(), *differs, score.fitness, score.failure, fell,
            None if fell is None else chosen.metrics[fell], None if fell is None else score.metrics[fell],
        ))
    return tuple(r for kind in CHANGES for r in found[kind])


def _fell(chosen: dict[str, float], other: dict[str, float], weights: dict[str, float]) -> str | None:
    """The weighted metric whose log term dropped the most from ``chosen`` to ``other``."""
    drops = {
        m: w * (math.log(max(chosen[m], qs.FLOOR)) - math.log(max(other[m], qs.FLOOR)))
        for m, w in weights.items() if w > 0 and m in chosen and m in other
    }
    metric = max(drops, key=drops.get, default=None)
    return metric if metric is not None and drops[metric] > 0 else None


def state_curve(chosen: Score, scores: list[Score]) -> tuple[StatePoint, ...]:
    """The best fitness per fitted state count among the evaluations with the chosen groups."""
    best: dict[int, Score] = {}
    for score in _unique([*scores, chosen]):
        if not score.ok or set(score.candidate.groups) != set(chosen.candidate.groups) or score.n_states is None:
            continue
        held = best.get(score.n_states)
        if held is None or (-score.fitness, score.candidate.key()) < (-held.fitness, held.candidate.key()):
            best[score.n_states] = score
    return tuple(
        StatePoint(n, s.fitness, s.candidate.key(), s.candidate == chosen.candidate) for n, s in sorted(best.items())
    )


def _unique(scores: list[Score]) -> list[Score]:
    return list({s.candidate.key(): s for s in scores}.values())
