"""One search candidate -> one score: groups -> preprocessing -> RCA -> HMM -> QS -> metrics.

``evaluate`` is pure: its random seed is derived from the run seed and the candidate itself,
so scheduling, caching and resuming cannot change a result. Every failure inside (numerical or
degenerate) comes back as a failed :class:`Score` with its reason, never as an exception.
"""

from __future__ import annotations

import collections
import hashlib
import itertools
import json
import time
import warnings
from dataclasses import dataclass, field, replace

import numpy as np

from evoskill import qs
from evoskill.blas import single_blas_thread
from evoskill.candidate import AUTO, Candidate
from evoskill.cluster import RCA
from evoskill.data import Dataset
from evoskill.feature_cache import cache_for
from evoskill.hmm import GaussianHMM
from evoskill.hmm.topology import make_topology
from evoskill.preprocess import Features, Preprocessor

# Metric weights of the fitness (a weighted geometric mean, see evoskill.qs.combine). Symmetry
# is reported but not weighted: it is a prior of mirrored tasks that a chain or a cycle fails,
# and it swings between neighbouring state counts. The held-out likelihood is the one metric
# that rewards states the data need; the sequence metrics are at their best for a coarse model
# whatever the data, so it weighs 2 (docs/scorer.md, "Evoskill 0.9.0").
DEFAULT_WEIGHTS = {
    "transition_sparsity": 1.0,
    "symmetry": 0.0,
    "determinacy": 1.0,
    "likelihood": 2.0,
    "consistency": 1.0,
    "recording_independence": 1.0,
    "occupancy": 1.0,
    "common_start": 1.0,
    "selection_coherence": 1.0,
    "selection_support": 1.0,
    "distinctness": 1.0,
}
@dataclass(frozen=True)
class Settings:
    """Everything besides the candidate that decides a score (from the search file)."""

    seed: int = 0
    preprocess: dict = field(default_factory=dict)  # overrides of the dataset's [preprocess]
    rca: dict = field(default_factory=lambda: {"max_clusters": 25, "max_samples": 3000})
    # The segmentation's HMM (covariance: the candidate's). EM stops on a relative gain below
    # 1e-6. Three starts (RCA's prototypes and two k-means++ seeds), the best after 3
    # iterations finished: one start often ends in a poor optimum (docs/scorer.md, 0.16.0).
    hmm: dict = field(default_factory=lambda: {"max_iter": 50, "tol": 1e-3, "rtol": 1e-6,
                                               "n_restarts": 3, "screen_iter": 3, "screen_keep": 1})
    level: float = 0.5  # QS indeterminacy: posterior below level ...
    margin: float = 0.1  # ... or within margin of the runner-up
    min_dwell_s: float = 0.5  # a run shorter than this (seconds) that returns is sporadic
    max_states: int = 12  # "auto" takes RCA's count, clipped to [2, max_states]
    folds: int = 2  # held-out folds: every recording cut into folds x interleave blocks ...
    scored_folds: int = 1  # ... of which this many folds are held out in turn (1: one half-split)
    interleave: int = 1  # blocks of each fold per recording, alternating (1: contiguous halves)
    # Groups the selection coherence weighs the candidate's selection against: the groups the
    # search may select (None: all of the dataset's groups).
    reference_groups: tuple[str, ...] | None = None
    weights: dict = field(default_factory=lambda: dict(DEFAULT_WEIGHTS))


@dataclass(frozen=True)
class Score:
    """The result of evaluating one candidate: its fitness, the metrics, and what the fit found."""

    candidate: Candidate
    fitness: float
    metrics: dict[str, float]
    n_states: int | None  # states of the fitted HMM
    n_clusters: int | None  # clusters RCA found
    seconds: float
    failure: str | None = None  # why the candidate failed; None if it was scored

    @property
    def ok(self) -> bool:
        return self.failure is None


def candidate_seed(run_seed: int, candidate: Candidate) -> int:
    """A 32-bit seed from the run seed and the candidate's key: the same in every process."""
    return _seed(f"{run_seed}|{candidate.key()}")


def clustering_seed(run_seed: int, candidate: Candidate) -> int:
    """RCA's seed: from the run seed and the genes RCA reads (the groups and the drop rule).

    Candidates that differ only in the state count, topology or covariance share one
    clustering, so the metrics read from it (the selection coherence) do not change with the
    state count by chance: with the candidate's own seed, the coherence of one group subset
    moved by up to 0.09 between neighbouring state counts on the suite's fixed-groups curves,
    as much as the likelihood moves over the whole range of counts (docs/scorer.md).
    """
    groups = "+".join(candidate.groups)
    return _seed(f"{run_seed}|rca|{groups}|{candidate.drop_threshold:g}/{candidate.drop_mode}")


def _seed(text: str) -> int:
    return int.from_bytes(hashlib.blake2b(text.encode(), digest_size=4).digest(), "little")


def evaluate(candidate: Candidate, dataset: Dataset, settings: Settings) -> Score:
    """Score ``candidate`` on ``dataset``; a failure is a Score with ``failure`` set."""
    start = time.perf_counter()
    try:
        with warnings.catch_warnings(), single_blas_thread():  # skinny products: threads only contend
            warnings.simplefilter("ignore")  # convergence chatter; failures are caught below
            with np.errstate(all="ignore"):
                score = _evaluate(candidate, dataset, settings)
    except Exception as error:  # a worker must never raise: the reason is the result
        score = _failed(candidate, f"{type(error).__name__}: {error}")
    if score.ok and not np.isfinite(score.fitness):
        score = replace(score, fitness=0.0, failure="fitness is not finite")
    return replace(score, seconds=time.perf_counter() - start)


def _failed(candidate: Candidate, reason: str, **known) -> Score:
    return Score(candidate, 0.0, {}, known.get("n_states"), known.get("n_clusters"), 0.0, reason)


@dataclass(frozen=True)
class Segmentation:
    """The fitted pieces behind a score: what the automaton export and the landscape reuse."""

    features: Features
    pipeline: Preprocessor  # fitted: replays the preprocessing on new recordings
    rca: RCA
    model: GaussianHMM
    states: np.ndarray  # Viterbi emission states, concatenated like features.X
    indeterminate: np.ndarray  # samples whose posterior is indeterminate
    occupancy: np.ndarray  # expected samples per state (the posteriors summed)
    loglik: float  # the fitted model's log-likelihood of features.X


class Degenerate(Exception):
    """The candidate yields no usable segmentation (the message says why)."""


def segment(candidate: Candidate, dataset: Dataset, settings: Settings) -> Segmentation:
    """Preprocess, cluster with RCA, fit the HMM, decode.

    The HMM's first start is RCA's prototypes; ``[hmm] n_restarts`` - 1 k-means++ seeds (two
    by default) run beside it, screened after ``screen_iter`` iterations, and the best
    training likelihood is kept: one start alone often ends in a poor local optimum.
    """
    seed = candidate_seed(settings.seed, candidate)
    cache = cache_for(dataset, settings.preprocess)
    features, pipeline = cache.features(candidate.groups)
    if not np.any(features.X.std(axis=0) > 0):
        raise Degenerate("the features are constant")
    rca = _clustering(candidate, features, cache, settings)
    n_states = rca.n_clusters_ if candidate.n_states == AUTO else int(candidate.n_states)
    n_states = min(int(n_states), settings.max_states)
    if n_states < 2:
        raise Degenerate("one state")
    model = _hmm(n_states, candidate, seed, settings)
    model.fit(features.X, features.lengths, init_means=rca.centers_)
    path = model.predict(features.X, features.lengths)
    loglik, gamma = model.score_samples(features.X, features.lengths)
    states, indeterminate = qs.harden_posteriors(gamma, path, settings.level, settings.margin)
    return Segmentation(features, pipeline, rca, model, states, indeterminate, gamma.sum(axis=0), loglik)


def fit_rca(candidate: Candidate, X: np.ndarray, settings: Settings) -> RCA:
    """RCA on the candidate's features, seeded by :func:`clustering_seed`."""
    return RCA(
        drop_threshold=candidate.drop_threshold,
        drop_mode=candidate.drop_mode,
        random_state=clustering_seed(settings.seed, candidate),
        **settings.rca,
    ).fit(X)


def _clustering_key(candidate: Candidate, settings: Settings) -> tuple:
    """What fit_rca reads, seed included."""
    return (settings.seed, candidate.groups, candidate.drop_threshold, candidate.drop_mode,
            json.dumps(settings.rca, sort_keys=True))


def _clustering(candidate: Candidate, features: Features, cache, settings: Settings) -> RCA:
    """The candidate's RCA, fitted once per worker for its groups and drop rule (the cache's)."""
    return cache.derived(("rca", *_clustering_key(candidate, settings)),
                         lambda: _slim(fit_rca(candidate, features.X, settings)))


def _explained(seg: Segmentation, candidate: Candidate, dataset: Dataset, settings: Settings):
    """The selection gains and cross-explained shares of the candidate's clustering (``seg.rca``,
    as :func:`segment` made it), kept with the clustering: they read nothing else."""
    def compute():
        return (selection_gains(seg.rca, seg.features, candidate, dataset, settings),
                cross_explained(seg.rca, seg.features, candidate, dataset))

    key = ("explained", settings.reference_groups, *_clustering_key(candidate, settings))
    return cache_for(dataset, settings.preprocess).derived(key, compute)


def _slim(rca: RCA) -> RCA:
    """``rca`` without its per-sample memberships of the training data (a kept clustering must
    stay small); its labels stay, in the smallest integer type, for the selection gains."""
    del rca.memberships_
    rca.labels_ = rca.labels_.astype(np.min_scalar_type(max(rca.n_clusters_ - 1, 0)))
    return rca


def _hmm(n_states: int, candidate: Candidate, seed: int, settings: Settings) -> GaussianHMM:
    return GaussianHMM(n_states, topology=candidate.topology, covariance=candidate.covariance,
                       random_state=seed, **settings.hmm)


def _evaluate(candidate: Candidate, dataset: Dataset, settings: Settings) -> Score:
    try:
        seg = segment(candidate, dataset, settings)
    except Degenerate as reason:
        return _failed(candidate, f"degenerate: {reason}")
    return score_segmentation(seg, candidate, dataset, settings)


def score_segmentation(seg: Segmentation, candidate: Candidate, dataset: Dataset, settings: Settings) -> Score:
    """The QS metrics and fitness of a segmentation (``seconds`` is left at 0)."""
    n_states, n_clusters = seg.model.n_states, int(seg.rca.n_clusters_)
    lengths = seg.features.lengths
    reason = qs.degenerate_reason(qs.split(seg.states, lengths), n_states)  # segment() refused constant features
    if reason is not None:
        return _failed(candidate, f"degenerate: {reason}", n_states=n_states, n_clusters=n_clusters)
    sequences = qs.split(structure_states(seg, settings), lengths)

    def fit_hmm(X, lengths):  # one start per fold: the held-out gain ranks, it decodes nothing
        model = _hmm(n_states, candidate, seg.model.random_state, settings)
        return model.set_params(n_restarts=1).fit(X, lengths, init_means=seg.rca.centers_)

    metrics = qs.QSMetrics.compute(
        sequences,
        n_states,
        min_dwell=min_dwell_samples(dataset, settings),
        indeterminate_masks=qs.split(seg.indeterminate, lengths),
        likelihood_gain=heldout_gain(seg.features, fit_hmm, settings.folds, seg.model.covariance,
                                     settings.scored_folds, settings.interleave,
                                     seg.model.topology_.min_length),
    ).as_dict()
    metrics["distinctness"] = distinctness(seg)
    gains, cross = _explained(seg, candidate, dataset, settings)
    metrics["selection_coherence"] = qs.selection_coherence(gains, candidate.groups)
    metrics["selection_support"] = qs.selection_support(gains, cross, candidate.groups)
    return Score(candidate, qs.combine(metrics, settings.weights), metrics, n_states, n_clusters, 0.0)


def structure_states(seg: Segmentation, settings: Settings) -> np.ndarray:
    """The states the sequence metrics read: the fitted path, or a free decoding of it.

    A topology with structural zeros writes its order into the path: a left-right chain
    visits 0, 1, ..., K-1 once in every recording, so consistency, transition sparsity and the
    common start score 1 whatever the data show (a symmetric chain, its palindrome, likewise).
    Such a model's sequences are decoded again by ``GaussianHMM.unconstrained``: the fitted
    emissions, no order, and each state's mean run length ``d`` in the fitted path as its
    dwell (self-transition ``1 - 1/d``; the fitted self-transitions would not do: a chain's
    last state cannot be left). Its posteriors are hardened as the fitted model's are, and
    the metrics score the order the data show (docs/scorer.md). The other metrics, and the
    automaton, keep the fitted model's path.
    """
    n_states = seg.model.n_states
    if make_topology(seg.model.topology, n_states).transitions.all():
        return seg.states
    values, _, dwell = qs.runs(seg.states, seg.features.lengths)
    mean_run = np.bincount(values, dwell, n_states) / np.maximum(np.bincount(values, minlength=n_states), 1)
    free = seg.model.unconstrained(1.0 - 1.0 / np.maximum(mean_run, 1.0))
    X, lengths = seg.features.X, seg.features.lengths
    _, gamma = free.score_samples(X, lengths)
    states, _ = qs.harden_posteriors(gamma, free.predict(X, lengths), settings.level, settings.margin)
    return states


def min_dwell_samples(dataset: Dataset, settings: Settings) -> int:
    rates = [r.rate_hz for r in dataset.recordings if r.rate_hz]
    if not rates:  # no sampling rate known: one smoothing window
        return max(2, int(dataset.preprocess.get("smoothing_window", 5)))
    return max(2, int(round(settings.min_dwell_s * min(rates))))


def selection_gains(rca: RCA, features: Features, candidate: Candidate, dataset: Dataset,
                    settings: Settings) -> dict[str, float]:
    """The group gains the selection coherence reads: how well the candidate's RCA clusters
    (each sample at its nearest prototype) explain each reference group.

    The clusters, not the HMM's states: RCA describes the selected feature space finely
    (10-18 prototypes on the suite's tasks) and whatever the state count, so a coarse model of
    one group cannot hide another group that its feature space explains, and a weak
    informative group is judged by what the selection carries, not by one state count
    (docs/scorer.md). ``rca`` must have been fitted on ``features.X``: its labels are read.
    """
    if len(rca.labels_) != len(features.X):
        raise ValueError(f"rca was fitted on {len(rca.labels_)} samples, the features hold {len(features.X)}")
    return reference_gains(rca.labels_, candidate, dataset, settings)


#: The cross-explained shares read every ceil(n / CROSS_SAMPLES)-th sample: a share of
#: variance needs no more, and the cost stays bounded on long recordings.
CROSS_SAMPLES = 5000


def cross_explained(rca: RCA, features: Features, candidate: Candidate, dataset: Dataset) -> dict[str, float]:
    """Per selected group g, how much of its gain under the candidate's RCA clusters the rest of
    the selection keeps: g's gain when each sample goes to its nearest prototype on the other
    selected groups' columns only, over its gain under RCA's own labels (``qs.group_gains``;
    0 where the latter is 0). Empty for one group. ``rca`` must have been fitted on
    ``features.X``."""
    if len(candidate.groups) < 2:
        return {}
    step = -(-len(features.X) // CROSS_SAMPLES)
    X, own_labels, centers = features.X[::step], rca.labels_[::step], rca.centers_
    bounds = np.cumsum([0] + [len(dataset.groups[name]) for name in candidate.groups])
    blocks = [slice(a, b) for a, b in zip(bounds, bounds[1:])]
    # squared distance to each prototype on every column but g's, less |x|^2 (the same for all
    # prototypes): the sum over the other groups h of |c_h|^2 - 2 x_h . c_h
    partial = [(centers[:, block] ** 2).sum(axis=1) - 2.0 * (X[:, block] @ centers[:, block].T)
               for block in blocks]
    total = sum(partial)
    alone = qs.group_gains(own_labels, X, dict(zip(candidate.groups, blocks)))
    shares = {}
    for name, block, own in zip(candidate.groups, blocks, partial):
        kept = qs.group_gains((total - own).argmin(axis=1), X[:, block], {name: slice(None)})[name]
        shares[name] = kept / alone[name] if alone[name] > 0 else 0.0
    return shares


def coherent_groups(candidate: Candidate, dataset: Dataset, settings: Settings) -> tuple[str, ...]:
    """The selection that the candidate's RCA clusters explain: every reference group whose
    gain (:func:`selection_gains`) is at least half the best one's, in the reference order.

    Under those clusters it is the selection of highest coherence: a group counts for the
    coherence as ``r`` when selected and as ``1 - r`` when left out, so it belongs in exactly
    when ``r >= 1/2``. Where a skill shows in several groups, or in copies of one sensor, every
    selection short of all of them is charged for the groups it leaves out, and the final
    sweep reaches them in one step from any one of them (docs/runs.md, "The final sweep").
    Constant features give the candidate's own groups.
    """
    cache = cache_for(dataset, settings.preprocess)
    features, _ = cache.features(candidate.groups)
    if not np.any(features.X.std(axis=0) > 0):
        return candidate.groups
    gains = selection_gains(_clustering(candidate, features, cache, settings), features, candidate, dataset, settings)
    best = max(gains.values())
    if not best > 0:
        return candidate.groups
    return tuple(name for name, gain in gains.items() if gain >= best / 2)


def reference_gains(states: np.ndarray, candidate: Candidate, dataset: Dataset, settings: Settings) -> dict[str, float]:
    """How well ``states`` (any labels of the samples) explain each reference group
    (qs.group_gains on its features)."""
    names = list(dict.fromkeys([*(settings.reference_groups or dataset.group_names), *candidate.groups]))
    features, _ = cache_for(dataset, settings.preprocess).features(names)
    bounds = np.cumsum([0] + [len(dataset.groups[name]) for name in names])
    return qs.group_gains(states, features.X, {name: slice(a, b) for name, a, b in zip(names, bounds, bounds[1:])})


def heldout_gain(features: Features, fit_hmm, folds: int, covariance: str, scored: int | None = None,
                 interleave: int = 1, min_block: int = 1) -> float:
    """Held-out log-likelihood gain of the HMM over one Gaussian, nats per sample per dimension.

    Every recording is cut into ``folds * interleave`` equal blocks, and held-out fold ``f``
    holds block ``j`` of recording ``i`` when ``(j - i) mod folds == f``: each fold is scored
    by an HMM fitted on the other blocks (neighbouring training blocks joined into one
    sequence), against the *baseline*: one Gaussian (same covariance type) fitted to all of
    the candidate's samples, the held-out ones included. So every fold trains on every
    recording, and the gain measures whether the states generalise to unseen samples rather
    than whether whole recordings resemble each other: with few recordings (four wiping
    demonstrations) whole-recording folds scored every state count below one Gaussian
    (docs/scorer.md). Only the first ``scored`` folds are fitted and scored (all if None):
    the search scores one, a deterministic half-split in the spirit of Celeux and Durand's
    half-sampling (Comput. Stat. 2008), at half the cost of both. Per sample and per
    dimension, the gain compares feature sets of different sizes.

    Contiguous halves (``interleave = 1``, the default) hold out a whole phase of a recording,
    the approach of a wiping demonstration say, and train that phase on the other recordings
    alone. With ``interleave`` > 1 the folds' blocks alternate along each recording, so every
    phase longer than one block is partly trained on and partly held out in every recording
    (tried as the default and not adopted: docs/scorer.md, "alternating held-out blocks"). A
    recording too short for blocks of ``min_block`` samples (a chain's positions) gets fewer
    blocks, at least ``folds``.

    The baseline is the model without states at its best, so the gain counts only what the
    states predict beyond the features' own spread. A baseline fitted on the training blocks
    alone would fail wherever the held-out blocks lie where the training blocks seldom went (a
    random walk, a drift, a channel pinned at one rail in one half and at the other in the
    other), and the states would gain by that failure: a two-state model of such a walk read
    9.9 nats per value against the training blocks' Gaussian, 0.38 against this one
    (docs/scorer.md, 0.19.0). Where the halves share one distribution the two baselines agree.

    The HMM scores the held-out blocks with the baseline Gaussian mixed into every state at
    weight ``1 / (n_train + 1)`` (``GaussianHMM.with_background``; the chance of a sample
    from a source not seen in ``n_train`` samples, as in a Chinese-restaurant prior with
    concentration 1). A held-out sample unlike every state, from a branch or a posture that
    only the held-out blocks hold, then costs at most ``log(n_train + 1)`` nats against the
    baseline instead of tens per dimension, and cannot swamp what the states explain of the
    other samples (docs/scorer.md, 0.11.0).
    """
    blocks = []
    for sequence in features.sequences():
        rounds = min(interleave, max(1, len(sequence) // (folds * min_block)))
        blocks.append(np.array_split(sequence, folds * rounds))
    gain, n_values, baseline = 0.0, 0, None
    for fold in range(folds if scored is None else scored):
        train, test = [], []
        for i, parts in enumerate(blocks):
            held = [(j - i) % folds == fold for j in range(len(parts))]
            for is_held, run in itertools.groupby(range(len(parts)), key=held.__getitem__):
                block = np.concatenate([parts[j] for j in run])
                if len(block):
                    (test if is_held else train).append(block)
        X_train, X_test = np.concatenate(train), np.concatenate(test)
        model = fit_hmm(X_train, [len(s) for s in train])
        if baseline is None:  # the same for every fold
            baseline = gaussian_fit(features.X, covariance, model.min_covar)
        defended = model.with_background(*baseline, 1.0 / (len(X_train) + 1))
        hmm_loglik = defended.score(X_test, [len(s) for s in test])
        gain += hmm_loglik - gaussian_score(X_test, *baseline, covariance)
        n_values += X_test.size
    return gain / n_values


# The merge test's threshold, nats per sample of the two states. Merging two Gaussians of equal
# variance whose means lie delta standard deviations apart costs 1/2 log(1 + delta^2 / 4) per
# sample: 0.11 at delta = 1. States closer than about one standard deviation count as one.
MERGE_COST = 0.1


def distinctness(seg: Segmentation) -> float:
    """The merge test of the fitted states: ``qs.distinctness`` of each state and its nearest.

    A pair (:func:`nearest_pairs`) is *separated* when merging its emissions
    (``GaussianHMM.score_merged``) costs more than ``MERGE_COST`` nats of log-likelihood per
    sample of the two states. The test is an effect size on all the data, not a held-out
    comparison: on a single held-out half, a real sensor's drift made two clearly different
    states of the wiping data look alike (docs/scorer.md).
    """
    X, lengths, occupancy = seg.features.X, seg.features.lengths, seg.occupancy
    pairs = nearest_pairs(seg.model)
    merged = seg.model.score_merged(X, lengths, pairs, occupancy)
    separated = seg.loglik - merged > MERGE_COST * occupancy[pairs].sum(axis=1)
    return qs.distinctness(seg.model.n_states, pairs, separated)


def nearest_pairs(model: GaussianHMM) -> np.ndarray:
    """Each state with its nearest state, (pairs, 2) without repeats.

    Nearest by the squared distance of the means in units of the two states' variances,
    ``sum_d (mu_ad - mu_bd)^2 / (s2_ad + s2_bd)`` (the diagonal of full covariances).
    """
    means, variances = state_moments(model)
    distance = (((means[:, None] - means[None]) ** 2) / (variances[:, None] + variances[None])).sum(-1)
    np.fill_diagonal(distance, np.inf)
    pairs = np.sort(np.column_stack([np.arange(len(means)), distance.argmin(axis=1)]), axis=1)
    return np.unique(pairs, axis=0)


def state_moments(model: GaussianHMM) -> tuple[np.ndarray, np.ndarray]:
    """Each state's mean and per-feature variances, (n_states, n_features) each: the diagonal
    of full covariances; a mixture state's moments are those of the whole mixture."""
    means, variances = np.asarray(model.means_), np.asarray(model.covars_)
    if model.covariance == "full":
        variances = np.diagonal(variances, axis1=-2, axis2=-1)
    elif model.covariance == "spherical":
        variances = np.repeat(variances[..., None], means.shape[-1], axis=-1)
    if model.n_mix == 1:
        return means, variances
    weights = np.asarray(model.weights_)[..., None]
    mean = (weights * means).sum(axis=1)
    return mean, (weights * (variances + means ** 2)).sum(axis=1) - mean ** 2


# A transit's visits are passages between two different states, each shorter than this share
# of the median visit of both (and of the runs it passes between); its mean lies within
# TRANSIT_OFF_SEGMENT of the segment between theirs (root mean square over the features, in its
# own standard deviations).
TRANSIT_SHORTER = 0.5
TRANSIT_OFF_SEGMENT = 1.0


def transits(sequences, means, variances, min_dwell) -> tuple[int, ...]:
    """The transit states of a fitted model: states that hold the way between two others.

    Runs shorter than ``min_dwell`` are absorbed first (``qs.filter_short_runs``). A state is
    a transit when at least half of its samples lie in visits that pass from one state to
    another (in one sequence) and are short (``TRANSIT_SHORTER``), and its mean lies on the
    segment between the two states it passes between most often (``TRANSIT_OFF_SEGMENT``).
    A transit is the trail of a movement from one posture to the next, which smoothing and
    sampling make and which the likelihood rewards modelling, but no state the skill dwells
    in. A brief state of its own (a grasp between a reach and a lift) lies off that segment.
    On Robonaut the transits of 7-10 state fits last 6 samples against 40-70 for the true
    states, and lie 0.1-0.7 standard deviations off their segment against 1.6-3.0
    (docs/scorer.md).

    A visit's neighbours are the nearest runs on either side that it is short against, so a
    trail split into two brief states passes between the dwelt states around both; a state
    dwelt in at length in some recordings stays a state, however often others pass through it
    briefly (docs/scorer.md, 0.14.0).
    """
    runs = [qs.runs(qs.filter_short_runs(s, min_dwell)) for s in sequences if len(s)]
    if not runs:
        return ()
    visits = np.concatenate([values for values, _, _ in runs])
    dwell = np.concatenate([length for _, _, length in runs])
    median = np.array([np.median(dwell[visits == j]) if np.any(visits == j) else 0.0
                       for j in range(len(means))])
    passages = collections.defaultdict(list)  # state -> its short passages, (from, to) sorted
    passage_samples = np.zeros(len(means))
    for values, _, length in runs:
        for i in range(1, len(values) - 1):
            state, n = values[i], length[i]
            before = _dwelt_neighbour(values, length, i, -1)
            after = _dwelt_neighbour(values, length, i, 1)
            if (before is not None and after is not None and before != after
                    and n < TRANSIT_SHORTER * min(median[before], median[after])):
                passages[state].append((min(before, after), max(before, after)))
                passage_samples[state] += n
    samples = np.bincount(visits, weights=dwell, minlength=len(means))
    found = []
    for state in range(len(means)):
        if not passages[state] or 2 * passage_samples[state] < samples[state]:
            continue
        (a, b), _ = collections.Counter(passages[state]).most_common(1)[0]
        if _off_segment(means[state], variances[state], means[a], means[b]) < TRANSIT_OFF_SEGMENT:
            found.append(state)
    return tuple(found)


def _dwelt_neighbour(values, length, i, step):
    """State of the nearest run before (step -1) or after (+1) run i that run i is short
    against (at least 1 / TRANSIT_SHORTER times as long); None if there is none."""
    j = i + step
    while 0 <= j < len(values) and length[j] * TRANSIT_SHORTER < length[i]:
        j += step
    return values[j] if 0 <= j < len(values) and values[j] != values[i] else None


def _off_segment(point, variances, start, end) -> float:
    """Distance of ``point`` from the segment [start, end], root mean square over the
    features in units of ``variances``."""
    direction = end - start
    along = np.clip(np.dot(point - start, direction) / max(np.dot(direction, direction), 1e-300), 0.0, 1.0)
    residual = point - (start + along * direction)
    return float(np.sqrt(np.mean(residual ** 2 / variances)))


def gaussian_fit(X, covariance, min_covar):
    """Mean and covariance parameter (in the HMM's form for ``covariance``) of one Gaussian
    fitted to ``X``, its eigenvalues (variances) floored at ``min_covar`` as in the HMM."""
    d = X.shape[1]
    if covariance == "full":
        eigenvalues, vectors = np.linalg.eigh(np.cov(X, rowvar=False, bias=True).reshape(d, d))
        return X.mean(axis=0), (vectors * np.maximum(eigenvalues, min_covar)) @ vectors.T
    variances = np.maximum(X.var(axis=0), min_covar)
    return X.mean(axis=0), (variances if covariance == "diag" else np.float64(variances.mean()))


def gaussian_loglik(X_train: np.ndarray, X_test: np.ndarray, covariance: str, min_covar: float) -> float:
    """Log-likelihood of ``X_test`` under one Gaussian fitted to ``X_train``.

    Variances (eigenvalues for full covariances) are floored at ``min_covar``, as in the HMM.
    """
    return gaussian_score(X_test, *gaussian_fit(X_train, covariance, min_covar), covariance)


def gaussian_score(X: np.ndarray, mean: np.ndarray, covar, covariance: str) -> float:
    """Log-likelihood of ``X`` under one Gaussian, ``covar`` in the HMM's form for
    ``covariance`` (as :func:`gaussian_fit` returns it)."""
    centred, d = X - mean, X.shape[1]
    if covariance == "full":
        eigenvalues, vectors = np.linalg.eigh(covar)
        projected = centred @ vectors
    else:
        eigenvalues, projected = np.broadcast_to(covar, (d,)), centred
    log_norm = d * np.log(2 * np.pi) + np.log(eigenvalues).sum()
    return float(-0.5 * (len(X) * log_norm + (projected**2 / eigenvalues).sum()))
