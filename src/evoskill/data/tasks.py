"""Simulated tasks with known truth: ``make_task(spec, seed) -> (Dataset, Truth)``.

A task is a skill of K qualitative states that every recording passes in an order given by
its shape:

- ``chain``: 1, 2, ..., K (left-right);
- ``cycle``: the states 1..K again and again, several loops per recording (wiping, stirring);
- ``mirrored``: 1, ..., K, ..., 1 (reach and withdraw);
- ``branching``: a common start, then one of two disjoint paths, then a common end.

Informative groups carry the state through prototypes in a few latent dimensions: the latent
signal blends the prototypes of the current and neighbouring states (a Gaussian-blurred step),
adds noise and a small offset per recording, and reaches the channels through a random linear
map with its own noise, scale and offset per channel. When ``one_group_suffices`` is false,
each informative group merges some pairs of states (it cannot tell them apart) and only all
of them together identify every state. A redundant group carries the same latent signal as
an informative group through another random map (or, with ``mirror``, as its mirror image)
with its own noise: either of the two is a right answer.

Distractor groups (``DISTRACTOR_KINDS``): white noise, slow drift, an unrelated periodic
signal, an offset per recording (it splits any state by recording), a constant group, a
saturated group (pinned at its rails), and a sign-flip group whose state prototypes flip sign
per recording (balanced), so its raw values do not identify the states.

Group names (``g01``, ``g02``, ...) are shuffled, so they say nothing of a group's role.
Segment durations vary per recording; values are quantised to 1e-4 so a written folder reads
back exactly. Everything is drawn from one ``numpy.random.Generator`` seeded by ``seed``.
"""

from __future__ import annotations

import json
import tomllib
import warnings
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path

import numpy as np
from scipy.special import ndtr

from evoskill.data.folder import finish_dataset
from evoskill.data.model import Dataset, Recording
from evoskill.data.spec import preprocess_settings
from evoskill.data.writer import write_dataset
from evoskill.errors import DatasetError, DatasetWarning
from evoskill.suggest import check_keys, did_you_mean

SHAPES = ("chain", "cycle", "mirrored", "branching")
DISTRACTOR_KINDS = ("noise", "drift", "periodic", "offset", "constant", "saturated", "signflip")
DECIMALS = 4
MIN_SEGMENT_SAMPLES = 10  # mean samples per segment a spec must allow
SEPARATION = 4.0  # minimum distance between latent prototypes, in units of the latent noise


@dataclass(frozen=True)
class TaskSpec:
    """What a task varies; ``check`` says what is allowed."""

    name: str = "task"
    shape: str = "chain"
    states: int = 4
    recordings: int = 6
    samples: int = 600  # mean samples per recording
    informative: int = 1  # informative groups (redundant copies not counted)
    one_group_suffices: bool = True  # each informative group alone separates every state
    redundant: int = 0  # informative groups that get a redundant copy
    mirror: bool = False  # redundant copies are mirror images (left/right arms)
    distractors: tuple[str, ...] = ("noise",)
    channels: tuple[int, int] = (2, 4)  # channels per group, drawn in this range
    loops: tuple[int, int] = (2, 4)  # cycle: loops per recording, drawn in this range
    noise: float = 1.0  # latent noise relative to the default; higher is harder
    duration_jitter: float = 0.2  # log-normal spread of segment durations per recording
    blur: float = 0.1  # transition blur, as a fraction of the mean segment length
    locations: int = 1  # recordings are spread round-robin over this many locations
    rate_hz: float = 10.0

    @property
    def n_groups(self) -> int:
        return self.informative + self.redundant + len(self.distractors)

    def max_segments(self) -> int:
        return {"chain": self.states, "cycle": self.states * self.loops[1],
                "mirrored": 2 * self.states - 1, "branching": self.states}[self.shape]

    def check(self) -> TaskSpec:
        """The spec itself, or a DatasetError naming the first thing out of range."""
        where = f"task '{self.name}'"
        _within(self.states, 2, 10, "states", where)
        _within(self.recordings, 2, 40, "recordings", where)
        _within(self.samples, 300, 5000, "samples", where)
        _within(self.n_groups, 2, 16, "groups (informative + redundant + distractors)", where)
        _within(self.informative, 1, 8, "informative", where)
        _within(self.redundant, 0, self.informative, "redundant", where)
        _within(self.locations, 1, self.recordings, "locations", where)
        for key, (low, high), (lo, hi) in (("channels", self.channels, (1, 12)), ("loops", self.loops, (1, 10))):
            if not lo <= low <= high <= hi:
                raise DatasetError(f"{where}: {key} must be [low, high] within [{lo}, {hi}], got {[low, high]}")
        if self.shape not in SHAPES:
            raise DatasetError(f"{where}: unknown shape '{self.shape}'{did_you_mean(self.shape, SHAPES)} (shapes: {', '.join(SHAPES)})")
        if self.shape == "branching" and self.states < 3:
            raise DatasetError(f"{where}: a branching task needs at least 3 states")
        for kind in self.distractors:
            if kind not in DISTRACTOR_KINDS:
                raise DatasetError(
                    f"{where}: unknown distractor '{kind}'{did_you_mean(kind, DISTRACTOR_KINDS)}"
                    f" (kinds: {', '.join(DISTRACTOR_KINDS)})"
                )
        if not self.one_group_suffices and self.informative < 2:
            raise DatasetError(f"{where}: one_group_suffices = false needs at least 2 informative groups")
        if not self.one_group_suffices and self.states < 3:
            raise DatasetError(f"{where}: one_group_suffices = false needs at least 3 states (with 2, a group "
                               "that confuses some states confuses both)")
        if self.samples / self.max_segments() < MIN_SEGMENT_SAMPLES:
            raise DatasetError(
                f"{where}: {self.samples} samples for up to {self.max_segments()} segments leaves fewer than "
                f"{MIN_SEGMENT_SAMPLES} samples per segment"
            )
        for key in ("noise", "duration_jitter", "blur", "rate_hz"):
            if not getattr(self, key) > 0:
                raise DatasetError(f"{where}: {key} must be positive, got {getattr(self, key)!r}")
        return self


def _within(value, low: int, high: int, key: str, where: str) -> None:
    if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
        raise DatasetError(f"{where}: {key} must be an integer in [{low}, {high}], got {value!r}")


def spec_from_dict(table: dict, where: str = "task") -> TaskSpec:
    """A TaskSpec from a TOML table (lists become tuples), checked."""
    names = [f.name for f in fields(TaskSpec)]
    check_keys(table, names, where, DatasetError)
    values = {k: tuple(v) if isinstance(v, list) else v for k, v in table.items()}
    try:
        spec = TaskSpec(**values)
        return spec.check()
    except TypeError as error:
        raise DatasetError(f"{where}: {error}") from error


@dataclass
class Truth:
    """What the search should find. ``labels`` (1..K per sample) are also each recording's labels."""

    task: str
    seed: int
    shape: str
    n_states: int
    informative: tuple[str, ...]  # every group that carries the state, redundant copies included
    redundant_sets: list[tuple[str, ...]]  # groups interchangeable with each other
    distractors: dict[str, str]  # group -> kind
    sequences: list[list[int]] = field(default_factory=list)  # per recording: states visited
    labels: list[np.ndarray] = field(default_factory=list, repr=False)

    def required(self) -> list[tuple[str, ...]]:
        """Sets of which a right selection has at least one member each (singletons for the rest)."""
        grouped = {g for s in self.redundant_sets for g in s}
        return [(g,) for g in self.informative if g not in grouped] + list(self.redundant_sets)

    def exactly_informative(self, groups) -> bool:
        """No distractor, and every required set met (either member of a redundant set)."""
        chosen = set(groups)
        return chosen <= set(self.informative) and all(chosen & set(s) for s in self.required())

    def to_dict(self) -> dict:
        body = asdict(self)
        body.pop("labels")
        body["informative"] = list(self.informative)
        body["redundant_sets"] = [list(s) for s in self.redundant_sets]
        return body


# -- the state sequences ----------------------------------------------------------------
def state_sequences(spec: TaskSpec, rng: np.random.Generator) -> list[list[int]]:
    """Per recording, the states (0-based) of its segments in order."""
    k = spec.states
    if spec.shape == "chain":
        return [list(range(k)) for _ in range(spec.recordings)]
    if spec.shape == "mirrored":
        return [list(range(k)) + list(range(k - 2, -1, -1)) for _ in range(spec.recordings)]
    if spec.shape == "cycle":
        loops = rng.integers(spec.loops[0], spec.loops[1] + 1, size=spec.recordings)
        return [list(range(k)) * int(n) for n in loops]
    return _branching(spec, rng)


def _branching(spec: TaskSpec, rng: np.random.Generator) -> list[list[int]]:
    k = spec.states
    end = 1 if k >= 4 else 0
    width = (k - 1 - end) // 2
    start = k - end - 2 * width
    prefix, suffix = list(range(start)), list(range(k - end, k))
    paths = [prefix + list(range(start, start + width)) + suffix,
             prefix + list(range(start + width, start + 2 * width)) + suffix]
    choice = rng.permutation(np.arange(spec.recordings) % 2)  # both paths, balanced
    return [paths[c] for c in choice]


def _segment_bounds(n_samples: int, states: list[int], weights: np.ndarray, jitter: float, rng) -> np.ndarray:
    """Segment boundaries in samples: [0, b1, ..., n]; durations from state weights x jitter."""
    durations = weights[states] * np.exp(rng.normal(0, jitter, size=len(states)))
    return np.concatenate([[0.0], np.cumsum(durations) / durations.sum() * n_samples])


def _state_weights(n: int, bounds: np.ndarray, states: list[int], k: int, sigma: float) -> np.ndarray:
    """Blurred one-hot of the segment at every sample, summed per state: rows sum to 1."""
    t = np.arange(n) + 0.5
    edges = ndtr((t[:, None] - bounds[None, 1:-1]) / sigma)
    edges = np.hstack([np.ones((n, 1)), edges, np.zeros((n, 1))])
    weights = np.zeros((n, k))
    np.add.at(weights.T, states, (edges[:, :-1] - edges[:, 1:]).T)
    return weights


# -- informative signals ----------------------------------------------------------------
def state_codes(spec: TaskSpec, rng: np.random.Generator) -> list[np.ndarray]:
    """Per informative group, a code per state; equal codes = states that group cannot tell apart."""
    k = spec.states
    if spec.one_group_suffices:
        return [np.arange(k) for _ in range(spec.informative)]
    merges = max(1, k // 3)
    for _ in range(1000):
        codes = [_merged_codes(k, merges, rng) for _ in range(spec.informative)]
        if len({tuple(c[s] for c in codes) for s in range(k)}) == k:
            return codes
    raise DatasetError(f"task '{spec.name}': found no state codes that identify every state together")


def _merged_codes(k: int, merges: int, rng: np.random.Generator) -> np.ndarray:
    order = rng.permutation(k)
    codes = np.arange(k)
    for i in range(merges):
        a, b = order[2 * i], order[2 * i + 1]
        codes[b] = codes[a]
    return np.unique(codes, return_inverse=True)[1]


def prototypes(n: int, dims: int, rng: np.random.Generator) -> np.ndarray:
    """``n`` points in ``dims`` dimensions at least SEPARATION apart."""
    scale = SEPARATION * max(1.0, n ** (1 / dims)) / 2
    while True:
        for _ in range(50):
            points = rng.normal(0, scale, size=(n, dims))
            gaps = np.linalg.norm(points[:, None] - points[None], axis=-1) + np.eye(n) * 1e9
            if gaps.min() >= SEPARATION:
                return points
        scale *= 1.2


@dataclass(frozen=True)
class _Channels:
    """A random linear map from latent dimensions to channels, with per-channel units."""

    mix: np.ndarray  # (dims, channels)
    scale: np.ndarray
    offset: np.ndarray
    noise: float

    @classmethod
    def draw(cls, dims: int, channels: int, rng: np.random.Generator) -> _Channels:
        mix = rng.normal(size=(dims, channels))
        mix /= np.linalg.norm(mix, axis=0, keepdims=True)
        return cls(mix, np.exp(rng.normal(0, 0.7, channels)), rng.normal(0, 5, channels), 0.3)

    def mirrored(self) -> _Channels:
        """The mirror image: the first channel reversed."""
        flip = np.ones(self.mix.shape[1])
        flip[0] = -1
        return _Channels(self.mix * flip, self.scale, self.offset * flip, self.noise)

    def apply(self, latent: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        clean = latent @ self.mix + rng.normal(0, self.noise, (len(latent), self.mix.shape[1]))
        return clean * self.scale + self.offset


@dataclass(frozen=True)
class _Informative:
    protos: np.ndarray  # (states, dims): each state's latent prototype
    channels: _Channels

    def latent(self, weights: np.ndarray, noise: float, rng: np.random.Generator) -> np.ndarray:
        shift = rng.normal(0, 0.3, self.protos.shape[1])  # per recording
        return weights @ self.protos + shift + rng.normal(0, noise, (len(weights), self.protos.shape[1]))


def _informative(codes: np.ndarray, n_channels: int, rng: np.random.Generator) -> _Informative:
    dims = min(n_channels, int(rng.integers(2, 4)))
    protos = prototypes(int(codes.max()) + 1, dims, rng)[codes]
    return _Informative(protos, _Channels.draw(dims, n_channels, rng))


# -- distractors --------------------------------------------------------------------------
def _distractor(kind: str, weights: np.ndarray, c: int, recording: int, sign: float, task: dict, rng) -> np.ndarray:
    """One recording's values of a distractor group of ``c`` channels (``weights``: its states)."""
    n = len(weights)
    t = np.arange(n)[:, None]
    if kind == "noise":
        return rng.normal(0, task["scale"], (n, c))
    if kind == "drift":
        walk = np.cumsum(rng.normal(size=(n, c)), axis=0)
        walk -= walk.mean(axis=0)
        return task["scale"] * 3 * walk / (np.abs(walk).max(axis=0) + 1e-9) + rng.normal(0, 0.2, (n, c))
    if kind == "periodic":
        period = task["period"] * np.exp(rng.normal(0, 0.1))
        phase = rng.uniform(0, 2 * np.pi) + task["phases"]
        return task["scale"] * 2 * np.sin(2 * np.pi * t / period + phase) + rng.normal(0, 0.3, (n, c))
    if kind == "offset":
        return task["offsets"][recording] + rng.normal(0, task["scale"], (n, c))
    if kind == "constant":
        return np.broadcast_to(task["level"], (n, c)).copy()
    if kind == "saturated":
        walk = np.cumsum(rng.normal(size=(n, c)), axis=0) + rng.normal(0, 2, (n, c))
        return np.clip(walk * 10, -task["level"], task["level"])
    signal = task["signal"]  # flipped around the channels' offsets, like a sensor mounted either way
    offset = signal.channels.offset
    return offset + sign * (signal.channels.apply(signal.latent(weights, 1.0, rng), rng) - offset)


def _distractor_constants(kind: str, c: int, spec: TaskSpec, rng) -> dict:
    """Per-task constants of a distractor group."""
    base = {"scale": float(np.exp(rng.normal(0, 0.5)))}
    if kind == "periodic":
        base.update(period=float(rng.uniform(15, 120)), phases=rng.uniform(0, 2 * np.pi, c))
    if kind == "offset":
        base["offsets"] = rng.normal(0, 6 * base["scale"], (spec.recordings, c))
    if kind in ("constant", "saturated"):
        base["level"] = np.round(rng.uniform(0.5, 5.0, c), DECIMALS)
    if kind == "signflip":
        base["signal"] = _informative(np.arange(spec.states), c, rng)
    return base


def _signs(n: int, rng: np.random.Generator) -> np.ndarray:
    """Per recording +1 or -1, balanced."""
    return rng.permutation(np.where(np.arange(n) % 2 == 0, 1.0, -1.0))


# -- the task ---------------------------------------------------------------------------
def _roles(spec: TaskSpec) -> list[tuple[str, int | None]]:
    """(role, source) per group: informative (source: its code index), redundant (source: the
    group it copies), or a distractor kind."""
    roles = [("informative", i) for i in range(spec.informative)]
    roles += [("redundant", i) for i in range(spec.redundant)]
    return roles + [(kind, None) for kind in spec.distractors]


def make_task(spec: TaskSpec, seed: int) -> tuple[Dataset, Truth]:
    """The dataset of ``spec`` drawn with ``seed``, and its truth."""
    spec.check()
    rng = np.random.default_rng(seed)
    roles = _roles(spec)
    names = [f"g{rank + 1:02d}" for rank in rng.permutation(len(roles))]
    widths = [int(w) for w in rng.integers(spec.channels[0], spec.channels[1] + 1, size=len(roles))]

    codes = state_codes(spec, rng)
    signals = {i: _informative(codes[src], widths[i], rng) for i, (role, src) in enumerate(roles) if role == "informative"}
    for i, (role, src) in enumerate(roles):
        if role == "redundant":
            original = signals[src]
            dims = original.protos.shape[1]
            channels = original.channels.mirrored() if spec.mirror else _Channels.draw(dims, widths[i], rng)
            widths[i] = channels.mix.shape[1]
            signals[i] = _Informative(original.protos, channels)
    constants = {i: _distractor_constants(role, widths[i], spec, rng)
                 for i, (role, _) in enumerate(roles) if role in DISTRACTOR_KINDS}
    signs = _signs(spec.recordings, rng)

    state_weight = np.exp(rng.normal(0, 0.3, spec.states))
    sequences = state_sequences(spec, rng)
    lengths = np.round(spec.samples * np.exp(rng.normal(0, 0.15, spec.recordings))).astype(int)
    lengths = np.clip(lengths, max(300, MIN_SEGMENT_SAMPLES * spec.max_segments()), 5000)

    order = sorted(range(len(roles)), key=lambda i: names[i])
    groups = {names[i]: tuple(f"{names[i]}_{c + 1}" for c in range(widths[i])) for i in order}
    columns = tuple(c for i in order for c in groups[names[i]])
    recordings = []
    for r, (states, n) in enumerate(zip(sequences, lengths)):
        bounds = _segment_bounds(int(n), states, state_weight, spec.duration_jitter, rng)
        weights = _state_weights(int(n), bounds, states, spec.states, max(0.5, spec.blur * n / len(states)))
        blocks = {}
        for i, (role, src) in enumerate(roles):
            if role == "informative":
                latent = signals[i].latent(weights, spec.noise, rng)
                blocks[i] = signals[i].channels.apply(latent, rng)
                for j, (other, copied) in enumerate(roles):
                    if other == "redundant" and copied == src:
                        blocks[j] = signals[j].channels.apply(latent, rng)
            elif role in DISTRACTOR_KINDS:
                blocks[i] = _distractor(role, weights, widths[i], r, signs[r], constants[i], rng)
        label = np.asarray(states)[np.searchsorted(bounds[1:-1], np.arange(n) + 0.5)] + 1
        recordings.append(Recording(
            name=f"rec{r + 1:02d}", location=r % spec.locations + 1, repetition=r // spec.locations + 1,
            columns=columns, values=np.round(np.hstack([blocks[i] for i in order]), DECIMALS),
            rate_hz=spec.rate_hz, labels=label.astype(np.int64),
        ))
    truth = Truth(
        task=spec.name, seed=seed, shape=spec.shape, n_states=spec.states,
        informative=tuple(sorted(names[i] for i, (role, _) in enumerate(roles) if role in ("informative", "redundant"))),
        redundant_sets=[tuple(sorted((names[src], names[j]))) for j, (role, src) in enumerate(roles) if role == "redundant"],
        distractors={names[i]: role for i, (role, _) in sorted(enumerate(roles), key=lambda e: names[e[0]])
                     if role in DISTRACTOR_KINDS},
        sequences=[[s + 1 for s in states] for states in sequences],
        labels=[rec.labels for rec in recordings],
    )
    return _dataset(spec, seed, groups, recordings), truth


def _dataset(spec: TaskSpec, seed: int, groups: dict, recordings: list[Recording]) -> Dataset:
    metadata = {
        "name": spec.name,
        "description": (
            f"Simulated {spec.shape} task: {spec.recordings} recordings, {len(groups)} groups; "
            "label = true qualitative state"
        ),
        "source": f"evoskill.data.tasks.make_task (seed {seed})",
        "license": "CC0-1.0",
    }
    preprocess = preprocess_settings({"smoothing_window": 5}, groups, spec.name)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DatasetWarning)  # constant distractors are meant
        return finish_dataset(spec.name, groups, recordings, preprocess, metadata)


def write_task(out_dir: str | Path, spec: TaskSpec, seed: int, overwrite: bool = False) -> Path:
    """The task as a dataset folder, with ``truth.json`` beside ``dataset.toml``."""
    dataset, truth = make_task(spec, seed)
    body = {**truth.to_dict(), "spec": {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(spec).items()}}

    def write_truth(folder: Path) -> None:  # in the new folder before it is moved into place
        (folder / "truth.json").write_text(json.dumps(body, indent=1) + "\n", encoding="utf-8")

    return write_dataset(dataset, out_dir, overwrite=overwrite, extra=write_truth)


# -- the suite file -----------------------------------------------------------------------
def load_suite(path: str | Path) -> dict[str, tuple[TaskSpec, int]]:
    """``[[task]]`` tables of a suite file: name -> (spec, seed), in file order."""
    path = Path(path)
    try:
        doc = tomllib.loads(path.read_text(encoding="utf-8"))
    except (OSError, tomllib.TOMLDecodeError) as error:
        raise DatasetError(f"cannot read suite file {path}: {error}") from error
    check_keys(doc, ["task"], str(path), DatasetError)
    suite = {}
    for index, table in enumerate(doc.get("task", []), start=1):
        where = f"{path}: task {index}"
        table = dict(table)
        seed = table.pop("seed", None)
        if isinstance(seed, bool) or not isinstance(seed, int):
            raise DatasetError(f"{where}: seed must be an integer, got {seed!r}")
        if "name" not in table:
            raise DatasetError(f"{where}: a task needs a name")
        if table["name"] in suite:
            raise DatasetError(f"{where}: task name '{table['name']}' is used twice")
        suite[table["name"]] = (spec_from_dict(table, where), seed)
    if not suite:
        raise DatasetError(f"{path}: no [[task]] tables")
    return suite


def suite_task(path: str | Path, name: str) -> tuple[TaskSpec, int]:
    suite = load_suite(path)
    if name not in suite:
        raise DatasetError(f"{path}: no task '{name}'{did_you_mean(name, suite)} ({len(suite)} tasks)")
    return suite[name]
