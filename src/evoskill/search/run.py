"""A search job: generations of an engine, evaluated in parallel, checkpointed after each one.

A checkpoint holds everything the rest of the run depends on: the population to evaluate
next, the engine's memory, the state of its random generator, the generation log, the best
candidate and how much of evaluations.csv belongs to it. Evaluations are pure and cached by
candidate key (the cache is rebuilt from evaluations.csv on resume), so a run resumed from
any checkpoint, with any number of workers, ends exactly as an uninterrupted run would. A
pruning search (evoskill.search.fidelity) scores each generation's new candidates cheaply
first and decides which to score fully from them and the cache alone.

When the generations are over, a final sweep (``[search] final_sweep``) selects groups
forward from the best candidate and from the selections that single groups' clusters explain
(:func:`forward_selection`), then scores every state count and
topology of the best candidates of the generations' :data:`SWEPT_SUBSETS` best group subsets
and of the forward selection's pick, and keeps the best of all. The engine proposes state
counts only through its variation operators, so the generations alone leave neighbouring
counts of the winning groups unscored, and a runner-up subset may beat the winner at a count
the search never tried (docs/runs.md, "The final sweep"). The sweep is recorded in the
checkpoint beside what it replaced, so a finished run reopened with higher limits drops it and
continues exactly as a run started with those limits would.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import numpy as np

from evoskill import __version__
from evoskill.candidate import AUTO, Candidate
from evoskill.data import Dataset
from evoskill.fitness import Score, Settings, coherent_groups
from evoskill.search.algorithms import ALGORITHMS
from evoskill.search.config import SearchOptions, SearchSpec
from evoskill.search.engine import Engine
from evoskill.search.fidelity import Evaluation, promoted, pruned
from evoskill.search.genome import GenomeCodec
from evoskill.search.nsga2 import pareto_front
from evoskill.search.parallel import Evaluator
from evoskill.search.progress import Console
from evoskill.search.signals import StopSignals
from evoskill.search.store import RunFolder, dataset_fingerprint, sha256_file


#: The final sweep covers the best candidates of this many group subsets (docs/scorer.md).
SWEPT_SUBSETS = 3


def sweep_around(tops: list[Candidate], codec: GenomeCodec) -> list[Candidate]:
    """The final sweep's candidates: each of ``tops`` with each state value and topology of the genome space."""
    return [replace(top, n_states=k, topology=t)
            for top in tops for k in codec.options["n_states"] for t in codec.options["topology"]]


def subset_key(candidate: Candidate) -> str:
    """Key of the candidate's subset: its groups and every gene but the state count and the
    topology, which the sweep varies."""
    return replace(candidate, n_states=AUTO, topology="ergodic").key()


def subset_leaders(scores, n: int = SWEPT_SUBSETS) -> list[Candidate]:
    """The best candidate of each of the ``n`` best group subsets among the successful ``scores``.

    A subset is a candidate's groups and every gene but the state count and the topology, which
    the sweep varies. Subsets rank by their best fitness, ties to the smaller key, as the best.
    """
    leaders: dict[str, Score] = {}
    for score in sorted((s for s in scores if s.ok), key=lambda s: (-s.fitness, s.candidate.key())):
        leaders.setdefault(subset_key(score.candidate), score)
    return [score.candidate for score in list(leaders.values())[:n]]


def forward_selection(template: Candidate, groups: tuple[str, ...], score, coherent=None) -> Score | None:
    """Greedy forward selection of groups (Kohavi and John 1997, "Wrappers for feature subset
    selection"): every group alone, then the best selection with each other group added, while
    the best of a round beats the round before. Every other gene is the template's.

    A GA samples few small subsets among many groups, and the fitness of a subset is not
    monotone in its groups: a few distractors together may outscore some of them with the
    informative group, so no one-group step leads from such a pick to the informative group
    alone. Nor can one-group steps reach a skill that shows in several groups or in copies of
    one sensor: every selection short of all of them is charged for the groups it leaves out,
    and scores below a distractor alone. So the first round also scores ``coherent(c)`` of the
    template and of every group alone, the selection their clusters explain
    (evoskill.fitness.coherent_groups), where given. ``score`` maps a list of candidates to
    their scores (cached by the caller). Returns the best score found (ties to the smaller
    key), None if every candidate failed.
    """
    singles = [(g,) for g in groups]
    starts = [template, *(replace(template, groups=t) for t in singles)] if coherent else []
    explained = [set(coherent(c)) for c in starts]
    trials = list(dict.fromkeys([*singles, *(tuple(g for g in groups if g in e) for e in explained)]))
    trials = [t for t in trials if t]
    current = None
    while trials:
        scores = [s for s in score([replace(template, groups=t) for t in trials]) if s.ok]
        if not scores:
            break
        top = min(scores, key=lambda s: (-s.fitness, s.candidate.key()))
        if current is not None and top.fitness <= current.fitness:
            break
        current = top
        selected = top.candidate.groups
        trials = [tuple(g for g in groups if g in selected or g == new) for new in groups if new not in selected]
    return current


def with_selection(leaders: list[Candidate], selected: Score | None) -> list[Candidate]:
    """The generations' subset leaders, and the forward selection's pick if its subset is not
    among them. The pick is added, never ranked in: a runner-up subset that the sweep lifts
    above every other may score below the pick before the sweep."""
    if selected is None or subset_key(selected.candidate) in map(subset_key, leaders):
        return leaders
    return leaders + [selected.candidate]


def final_sweep(best: Candidate, leaders: list[Candidate], codec: GenomeCodec, score, dataset: Dataset,
                settings: Settings, forward_done=lambda: None) -> None:
    """The final sweep: the forward selection of groups from ``best`` (its first round also
    from the coherent selections, :func:`evoskill.fitness.coherent_groups`), then every state
    count x topology of the ``leaders`` (:func:`subset_leaders`) and of the selection's pick.

    ``score`` maps a list of candidates to their scores (cached by the caller); the best of
    everything it scored is the caller's to keep. ``forward_done()`` is called between the two
    stages.
    """
    selected = forward_selection(best, codec.space.groups, score,
                                 lambda c: coherent_groups(c, dataset, settings))
    forward_done()
    score(sweep_around(with_selection(leaders, selected), codec))


def make_engine(spec: SearchSpec, codec: GenomeCodec) -> Engine:
    """The spec's engine, from the registry (evoskill.search.algorithms)."""
    return ALGORITHMS[spec.search.algorithm].make(codec, spec.search.population, spec.objectives())


@dataclass
class RunState:
    """The body of a checkpoint."""

    search_sha256: str
    generation: int  # generations finished
    population: list[list[int]]  # genomes to evaluate next
    engine: dict
    rng: dict  # numpy bit generator state
    log: list[dict]
    best: dict | None  # {"key", "fitness"}
    stagnant: int  # generations since the best last improved
    elapsed: float  # seconds spent in generations, over every session
    evaluations: dict  # extent of evaluations.csv: {"bytes", "sha256"}
    finished: str | None = None  # why the run stopped: generations | stagnation | time limit
    # after the final sweep: {"evaluations", "cache_hits", "seconds", "best_before", "evaluations_before"}
    sweep: dict | None = None

    def sweep_due(self, options: SearchOptions) -> bool:
        """Whether the final sweep is still to do once the generations are over."""
        return options.final_sweep and self.best is not None and self.sweep is None


def create(spec: SearchSpec, search_file: Path, out: Path, overrides: dict, dataset: Dataset) -> RunFolder:
    """A new run folder and its first checkpoint (the initial population, not yet evaluated)."""
    info = {
        "name": spec.name, "search_file": str(search_file.resolve()), "dataset": spec.dataset,
        "dataset_sha256": dataset_fingerprint(dataset),
        "groups": list(spec.genome.groups), "overrides": overrides, "evoskill_version": __version__,
        "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
    }
    folder = RunFolder.create(out, search_file, info)
    codec = GenomeCodec(spec.genome)
    rng = np.random.default_rng(spec.seed)
    population = make_engine(spec, codec).ask(rng)
    extent = folder.append_evaluations(0, [])
    state = RunState(
        search_sha256=sha256_file(folder.search_file), generation=0, population=[list(g) for g in population],
        engine={}, rng=rng.bit_generator.state, log=[], best=None, stagnant=0, elapsed=0.0, evaluations=extent,
    )
    folder.checkpoints.save(asdict(state))
    return folder


class Search:
    """The generation loop of one run folder, from its latest usable checkpoint."""

    def __init__(self, folder: RunFolder, dataset: Dataset, console: Console):
        self.folder, self.dataset, self.console = folder, dataset, console
        self.spec = folder.spec()
        self.codec = GenomeCodec(self.spec.genome)
        self.engine = make_engine(self.spec, self.codec)
        self.rng = np.random.default_rng()
        self.cache: dict[str, tuple[int, Evaluation]] = {}
        self.state: RunState | None = None

    def run(self, workers: int, backend: str, scheduler: str | None) -> RunState:
        """Run generations until the run finishes; SIGINT/SIGTERM raise Stopped, never within a checkpoint."""
        with self.folder.lock(), StopSignals() as signals:
            self._load()
            self._apply_limits(signals)
            with Evaluator(self.dataset, self.spec.settings(), workers, backend, scheduler,
                           cheap=self.spec.cheap_settings(), stop=signals) as evaluator:
                while self.state.finished is None:
                    self._generation(evaluator, signals)
                if self.state.sweep_due(self.spec.search):
                    self._sweep(evaluator, signals)
        return self.state

    def _load(self) -> None:
        """The latest usable checkpoint; evaluations.csv cut back to what it recorded."""
        body, note = self.folder.checkpoint()
        if note:
            self.console.message(f"warning: {note}")
        self.state = RunState(**body)
        if self.state.engine:
            self.engine.restore(self.state.engine)
        self.rng.bit_generator.state = self.state.rng
        self._read_cache()

    def _read_cache(self) -> None:
        """evaluations.csv cut back to the checkpoint's extent, and the cache rebuilt from it."""
        self.folder.truncate_evaluations(self.state.evaluations)
        self.cache = {e.score.candidate.key(): (g, e) for g, e in self.folder.read_evaluations(self.state.evaluations)}

    def _apply_limits(self, signals: StopSignals) -> None:
        """Limits changed since the checkpoint: reopen a finished run, or finish one now.

        The engine and generator are checkpointed after ``tell``, so asking them for the next
        population here gives the population an uninterrupted run with these limits would have had.
        """
        state = self.state
        finished = self._finished()
        if (finished is None) == (state.finished is None):
            return
        if finished is None and state.sweep is not None:  # reopened: the sweep comes again at the end
            state.best, state.evaluations = state.sweep["best_before"], state.sweep["evaluations_before"]
            state.sweep = None
            self._read_cache()
        state.finished = finished
        state.population = [] if finished else [list(g) for g in self.engine.ask(self.rng)]
        state.engine, state.rng = self.engine.state(), self.rng.bit_generator.state
        self._save(signals, state.generation - 1, [])

    def _generation(self, evaluator: Evaluator, signals: StopSignals) -> None:
        signals.check()
        state, options = self.state, self.spec.search
        start = time.perf_counter()
        genomes = [self.codec.check(g) for g in state.population]
        candidates = [self.codec.decode(g) for g in genomes]
        new = list({c.key(): c for c in candidates if c.key() not in self.cache}.values())
        self.console.generation_started(state, options, len(new), len(self._unscored(self._sweep_around())))
        fresh = self._evaluate(evaluator, new)
        for evaluation in fresh:
            self.cache[evaluation.score.candidate.key()] = (state.generation, evaluation)
        scores = [self.cache[c.key()][1].score for c in candidates]
        self.engine.tell(genomes, scores)

        improved = self._update_best([e.score for e in fresh if e.full])
        state.stagnant = 0 if improved else state.stagnant + 1
        seconds = time.perf_counter() - start
        state.elapsed += seconds
        row = {
            "generation": state.generation, "evaluations": len(new), "cache_hits": len(candidates) - len(new),
            "best_fitness": state.best["fitness"] if state.best else 0.0,
            "mean_fitness": float(np.mean([s.fitness for s in scores])),
            "diversity": self.codec.diversity(genomes), "seconds": round(seconds, 3),
            "best_key": state.best["key"] if state.best else "",
        }
        state.log.append(row)
        state.generation += 1
        state.finished = self._finished()
        state.population = [] if state.finished else [list(g) for g in self.engine.ask(self.rng)]
        state.engine, state.rng = self.engine.state(), self.rng.bit_generator.state

        self._save(signals, row["generation"], fresh)
        self.console.generation_finished(row, options.generations)

    def _sweep(self, evaluator: Evaluator, signals: StopSignals) -> None:
        """Forward selection of groups from the best candidate, then every state count x
        topology of the generations' best subsets' leaders and of the selection's pick; keep the
        best of all.

        Its evaluations are full (a pruning search's cheap pass decides nothing here) and enter
        evaluations.csv under the generation after the last, in one save at the end (a stop
        meanwhile loses them all, and resume does the sweep again); the engine never sees them.
        """
        signals.check()
        state = self.state
        start = time.perf_counter()
        before = {"best_before": state.best, "evaluations_before": state.evaluations}
        fresh: list[Evaluation] = []
        asked = 0

        def score(candidates: list[Candidate]) -> list[Score]:
            nonlocal asked
            asked += len(candidates)
            new = self._unscored(candidates)
            self.console.sweep_started(state, len(new), done=len(fresh))
            evaluations = [Evaluation(s) for s in evaluator.map(new, self.console.evaluated)]
            for evaluation in evaluations:
                self.cache[evaluation.score.candidate.key()] = (state.generation, evaluation)
            fresh.extend(evaluations)
            self._update_best([e.score for e in evaluations])
            return [self.cache[c.key()][1].score for c in candidates]

        forward = []
        final_sweep(self.cache[state.best["key"]][1].score.candidate, self._leaders(), self.codec, score,
                    self.dataset, self.spec.settings(), lambda: forward.append(len(fresh)))
        state.sweep = {
            "evaluations": len(fresh), "cache_hits": asked - len(fresh), "forward_evaluations": forward[0],
            "seconds": round(time.perf_counter() - start, 3), **before,
        }
        self._save(signals, state.generation, fresh)
        self.console.sweep_finished(state)

    def _leaders(self) -> list[Candidate]:
        """The best candidates of the best group subsets of the full evaluations so far."""
        return subset_leaders(evaluation.score for _, evaluation in self.cache.values() if evaluation.full)

    def _sweep_around(self) -> list[Candidate]:
        """The state-count sweep's candidates for the best so far, the forward selection's
        pick aside (none if the run does not sweep): the progress line's plan."""
        if not self.spec.search.final_sweep or self.state.best is None:
            return []
        return sweep_around(self._leaders(), self.codec)

    def _unscored(self, candidates: list[Candidate]) -> list[Candidate]:
        """Those of ``candidates`` without a full evaluation in the cache."""
        return [c for c in candidates if c.key() not in self.cache or not self.cache[c.key()][1].full]

    def _evaluate(self, evaluator: Evaluator, new: list[Candidate]) -> list[Evaluation]:
        """The evaluations of the new candidates: all full, or cheap first and full for the promoted."""
        options = self.spec.search
        if not options.prune:
            return [Evaluation(s) for s in evaluator.map(new, self.console.evaluated)]
        # The progress counts a candidate once its last evaluation is made (as the log does): the
        # pruned ones after the cheap pass, the promoted ones as their full scores come in. A
        # cheap score is never shown as the best so far.
        cheap = evaluator.map(new, cheap=True)
        best = self.state.best
        bar = None if best is None else self.cache[best["key"]][1].cheap_fitness
        promote = promoted(cheap, options.keep_fraction, bar)
        settled = promote.count(False)
        self.console.evaluated(settled, len(new))

        def progress(done: int, total: int, score: Score) -> None:
            self.console.evaluated(settled + done, len(new), score)

        full = iter(evaluator.map([s.candidate for s, p in zip(cheap, promote) if p], progress))
        return [Evaluation(next(full), cheap_fitness=s.fitness) if p else pruned(s) for s, p in zip(cheap, promote)]

    def _save(self, signals: StopSignals, generation: int, fresh: list[Evaluation]) -> None:
        """Append ``fresh`` to evaluations.csv, rewrite the logs, then the checkpoint; a stop
        asked for meanwhile happens right after."""
        state = self.state
        state.evaluations = self.folder.append_evaluations(generation, fresh)
        self.folder.write_generations(state.log)
        if self.spec.multi_objective:
            full = {e.score.candidate.key(): (g, e) for g, e in self.cache.values() if e.full}
            front = pareto_front([e.score for _, e in full.values()], self.spec.objectives())
            self.folder.write_pareto([full[s.candidate.key()] for s in front])
        self.folder.checkpoints.save(asdict(state))
        signals.check()

    def _update_best(self, fresh: list[Score]) -> bool:
        """Best = highest fitness, ties to the smaller key; True if it changed."""
        best = self.state.best
        changed = False
        for score in fresh:
            if score.ok and (best is None or (-score.fitness, score.candidate.key()) < (-best["fitness"], best["key"])):
                best, changed = {"key": score.candidate.key(), "fitness": score.fitness}, True
        self.state.best = best
        return changed

    def _finished(self) -> str | None:
        options, state = self.spec.search, self.state
        if state.generation >= options.generations:
            return "generations"
        if options.stagnation is not None and state.stagnant >= options.stagnation:
            return "stagnation"
        if options.time_limit is not None and state.elapsed >= options.time_limit:
            return "time limit"
        return None
