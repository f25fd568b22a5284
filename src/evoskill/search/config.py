"""The search file (TOML in ``searches/``): parsing and validation into a :class:`SearchSpec`.

Every section is optional except ``dataset``::

    name = "robonaut-demo"                # default: the file's stem
    description = "free text"
    dataset = "builtin:robonaut"          # or a dataset folder, relative to this file
    seed = 0                              # run seed: evaluation seeds and sampling derive from it
    workers = 2                           # parallel evaluation processes
    backend = "loky"                      # "loky" (local processes) | "dask" (a Dask cluster)
    scheduler = "tcp://127.0.0.1:8786"    # the Dask scheduler's address (backend "dask" only)

    [search]                              # the evolutionary search (evoskill run)
    algorithm = "ga"                      # "ga" | "pso" | "nsga2"
    population = 24
    generations = 20
    time_limit = 600                      # seconds; leave out (or "none") for no limit
    stagnation = 8                        # generations without improvement; leave out for none
    prune = false                         # score new candidates cheaply first (evoskill.search.fidelity)
    keep_fraction = 0.25                  # share of each batch, best by cheap fitness, scored fully
    cheap_max_iter = 10                   # Baum-Welch iterations of the cheap evaluation
    final_sweep = true                    # at the end: forward group selection, then the best subsets' state counts

    [genome]                              # the candidate space
    groups = ["SF", "SM", "T"]            # groups the mask may select; default: all of the dataset's
    states = [3, 8]                       # [min, max] state count
    auto_states = true                    # also allow "auto" = RCA's cluster count
    topologies = ["ergodic", "left-right", "symmetric"]
    drop_thresholds = [2.0]               # RCA drop threshold, percent
    drop_modes = ["harsh"]                # "harsh" | "soft"
    covariances = ["diag"]                # HMM covariance types: "diag" | "full" | "spherical"

    [scorer]                              # fitness.Settings fields of the same names
    weights = { symmetry = 0.0 }          # metric -> weight; the others keep their defaults
    level = 0.5
    margin = 0.1
    min_dwell_s = 0.5
    max_states = 12
    folds = 2                             # held-out folds (each recording's blocks taken in turn)
    scored_folds = 1                      # how many are held out in turn (1: one half-split)
    interleave = 1                        # blocks of each fold per recording, alternating (1: halves)

    [hmm]                                 # GaussianHMM keyword arguments (max_iter, n_restarts, ...)
    [rca]                                 # RCA keyword arguments (max_clusters, max_samples, ...)
    [preprocess]                          # overrides of the dataset's [preprocess]

    [landscape]                           # evoskill landscape
    sample = 500                          # evaluate a seeded random sample of the grid; default: all
    states = [3, 6]                       # state range of the grid; default: [genome] states

Only the keys a file gives override :class:`evoskill.fitness.Settings`, so the scorer's
defaults live in one place.
"""

from __future__ import annotations

import inspect
import os
from dataclasses import dataclass, field, replace
from pathlib import Path

from evoskill.candidate import GENES
from evoskill.cluster import DROP_MODES, RCA
from evoskill.data import Dataset, load_dataset
from evoskill.data.builtin import PREFIX as BUILTIN_PREFIX
from evoskill.data.spec import PREPROCESS_KEYS
from evoskill.errors import DatasetError, SearchFileError
from evoskill.fitness import DEFAULT_WEIGHTS, Settings
from evoskill.hmm import COVARIANCE_TYPES, TOPOLOGY_NAMES, GaussianHMM
from evoskill.preprocess import Preprocessor
from evoskill.search.algorithms import ALGORITHMS as ENGINES
from evoskill.search.fidelity import cheap_settings
from evoskill.search.genome import GenomeSpace
from evoskill.suggest import check_keys, did_you_mean
from evoskill.tomlfile import read_toml
from evoskill.validation import check_int, check_real, check_string, reported_as, validate_parameters

ALGORITHMS = tuple(ENGINES)  # the registered engines
BACKENDS = ("loky", "dask")
TOP_KEYS = (
    "name", "description", "dataset", "seed", "workers", "backend", "scheduler",
    "search", "genome", "scorer", "hmm", "rca", "preprocess", "landscape",
)
SEARCH_KEYS = (
    "algorithm", "population", "generations", "time_limit", "stagnation", "prune", "keep_fraction", "cheap_max_iter",
    "final_sweep",
)
GENOME_KEYS = ("groups", "states", "auto_states", "topologies", "drop_thresholds", "drop_modes", "covariances")
SCORER_KEYS = ("weights", "level", "margin", "min_dwell_s", "max_states", "folds", "scored_folds",
               "interleave")
LANDSCAPE_KEYS = ("sample", "states")
# Keyword arguments of the engines that the candidate or the run seed sets, and where.
SET_BY_CANDIDATE = {
    **{g.name: g.bound for g in GENES},
    "random_state": "the top-level seed",
}
# The dataset's unit-vector groups are its own business; the rest of [preprocess] may be overridden.
PREPROCESS_OVERRIDES = tuple(k for k in PREPROCESS_KEYS if k != "unit_vector")


@dataclass(frozen=True)
class SearchOptions:
    """[search]: how the evolutionary search runs."""

    algorithm: str = "ga"
    population: int = 24
    generations: int = 20
    time_limit: float | None = None  # seconds
    stagnation: int | None = None  # generations without improvement
    prune: bool = False  # multi-fidelity evaluation (evoskill.search.fidelity)
    keep_fraction: float = 0.25  # of each batch of new candidates, by cheap fitness, evaluated fully
    cheap_max_iter: int = 10  # Baum-Welch iterations of the cheap evaluation
    final_sweep: bool = True  # then forward group selection, and the 3 best subsets' state values x topologies


@dataclass(frozen=True)
class LandscapeOptions:
    """[landscape]: which part of the grid ``evoskill landscape`` evaluates."""

    sample: int | None = None  # None: the whole grid
    states: tuple[int, int] | None = None  # None: the genome's state range


@dataclass(frozen=True)
class SearchSpec:
    path: Path  # the search file
    name: str
    dataset: str  # an absolute dataset folder, or builtin:NAME
    description: str = ""
    seed: int = 0
    workers: int = 2
    backend: str = "loky"
    scheduler: str | None = None  # Dask scheduler address
    search: SearchOptions = SearchOptions()
    genome: GenomeSpace = GenomeSpace()
    landscape: LandscapeOptions = LandscapeOptions()
    scorer: dict = field(default_factory=dict)  # the Settings fields the file gives
    weights: dict = field(default_factory=dict)  # the metric weights the file gives
    hmm: dict = field(default_factory=dict)
    rca: dict = field(default_factory=dict)
    preprocess: dict = field(default_factory=dict)

    def settings(self) -> Settings:
        """fitness.Settings: its defaults, overridden by what the file gives."""
        base = Settings()
        return replace(
            base,
            seed=self.seed,
            preprocess={**base.preprocess, **self.preprocess},
            rca={**base.rca, **self.rca},
            hmm={**base.hmm, **self.hmm},
            weights={**base.weights, **self.weights},
            reference_groups=self.genome.groups,
            **self.scorer,
        )

    def cheap_settings(self) -> Settings | None:
        """The settings of the cheap evaluation, or None if the search does not prune."""
        if not self.search.prune:
            return None
        return cheap_settings(self.settings(), self.search.cheap_max_iter)

    @property
    def multi_objective(self) -> bool:
        """Whether the engine optimises the metric vector (a Pareto front) instead of the fitness."""
        return ENGINES[self.search.algorithm].multi_objective

    def objectives(self) -> list[str]:
        """The objectives of a multi-objective engine: the metrics that carry weight."""
        return [m for m, w in self.settings().weights.items() if w > 0]

    def landscape_space(self) -> GenomeSpace:
        """The genome space with the landscape's state range, if it has one."""
        if self.landscape.states is None:
            return self.genome
        return replace(self.genome, states=self.landscape.states)


def load_search(path: str | os.PathLike, dataset_override: str | os.PathLike | None = None) -> tuple[SearchSpec, Dataset]:
    """Parse the search file, load its dataset (or ``dataset_override``), check one against the other.

    The returned spec names the dataset actually loaded and lists the genome's groups
    explicitly, in the dataset's order.
    """
    spec = parse_search(path)
    if dataset_override is not None:
        spec = replace(spec, dataset=_dataset_source(str(dataset_override), Path.cwd()))
    try:
        dataset = load_dataset(spec.dataset)
    except DatasetError as error:
        raise DatasetError(f"dataset of {'--dataset' if dataset_override is not None else spec.path}: {error}") from None
    return replace(spec, genome=_groups_of(spec, dataset)), dataset


def parse_search(path: str | os.PathLike) -> SearchSpec:
    """Parse and validate a search file on its own; every error names the file and the key."""
    path = Path(path).expanduser().resolve()
    doc = read_toml(path, SearchFileError, "give the path of a search file (TOML)")
    where = str(path)
    check_keys(doc, TOP_KEYS, where, SearchFileError)
    if "dataset" not in doc:
        raise SearchFileError(
            f"{where}: 'dataset' is missing: give a dataset folder (relative to this file) "
            f"or {BUILTIN_PREFIX}NAME"
        )
    scorer, weights = _scorer(_section(doc, "scorer", where), where)
    max_states = scorer.get("max_states", Settings().max_states)
    genome = _genome(_section(doc, "genome", where), max_states, where)
    hmm = _engine_keywords(_section(doc, "hmm", where), GaussianHMM, "hmm", where)
    return SearchSpec(
        path=path,
        name=_string(doc.get("name", path.stem), "name", where),
        dataset=_dataset_source(_string(doc["dataset"], "dataset", where), path.parent),
        description=_string(doc.get("description", ""), "description", where),
        seed=_integer(doc.get("seed", 0), "seed", where, low=0),
        workers=_integer(doc.get("workers", 2), "workers", where, low=1),
        **_backend(doc, where),
        search=_search(_section(doc, "search", where), {**Settings().hmm, **hmm}["max_iter"], where),
        genome=genome,
        landscape=_landscape(_section(doc, "landscape", where), max_states, where),
        scorer=scorer,
        weights=weights,
        hmm=hmm,
        rca=_engine_keywords(_section(doc, "rca", where), RCA, "rca", where),
        preprocess=_preprocess(_section(doc, "preprocess", where), where),
    )


def with_overrides(
    spec: SearchSpec,
    *,
    seed: int | None = None,
    workers: int | None = None,
    backend: str | None = None,
    scheduler: str | None = None,
    population: int | None = None,
    generations: int | None = None,
    time_limit: float | None = None,
    stagnation: int | None = None,
    sample: int | None = None,
    landscape_states: tuple[int, int] | None = None,
) -> SearchSpec:
    """The spec with command-line values replacing the file's, validated like the file's."""
    where = "command line"
    if seed is not None:
        spec = replace(spec, seed=_integer(seed, "--seed", where, low=0))
    if workers is not None:
        spec = replace(spec, workers=_integer(workers, "--workers", where, low=1))
    if backend is not None or scheduler is not None:
        given = {"backend": backend or spec.backend, "scheduler": scheduler or spec.scheduler}
        spec = replace(spec, **_backend(given, where, flags=True))
    search = spec.search
    if population is not None:
        search = replace(search, population=_integer(population, "--population", where, low=2))
    if generations is not None:
        search = replace(search, generations=_integer(generations, "--generations", where, low=1))
    if time_limit is not None:
        search = replace(search, time_limit=_positive(time_limit, "--time-limit", where))
    if stagnation is not None:
        search = replace(search, stagnation=_integer(stagnation, "--stagnation", where, low=1))
    spec = replace(spec, search=search)
    landscape = spec.landscape
    if sample is not None:
        landscape = replace(landscape, sample=_integer(sample, "--sample", where, low=1))
    if landscape_states is not None:
        max_states = spec.scorer.get("max_states", Settings().max_states)
        landscape = replace(landscape, states=_state_range(list(landscape_states), "--states", max_states, where))
    return replace(spec, landscape=landscape)


# -- sections ---------------------------------------------------------------------------
def _section(doc: dict, name: str, where: str) -> dict:
    table = doc.get(name, {})
    if not isinstance(table, dict):
        raise SearchFileError(f"{where}: [{name}] must be a table, got {table!r}")
    return table


def _backend(table: dict, where: str, flags: bool = False) -> dict:
    """``backend`` and ``scheduler`` (from the file's top level or the command line)."""
    names = ("--backend", "--scheduler") if flags else ("backend", "scheduler")
    backend = _choice(table.get("backend", "loky"), names[0], BACKENDS, where)
    scheduler = table.get("scheduler")
    if scheduler is not None:
        scheduler = _string(scheduler, names[1], where)
    if backend == "dask" and not scheduler:
        raise SearchFileError(f"{where}: {names[0]} dask needs {names[1]}: the Dask scheduler's address")
    return {"backend": backend, "scheduler": scheduler}


def _search(table: dict, max_iter: int, where: str) -> SearchOptions:
    """[search]; ``max_iter``: the full evaluation's Baum-Welch iterations (a pruning search's cheap
    evaluation must stop before them)."""
    check_keys(table, SEARCH_KEYS, f"{where}: [search]", SearchFileError)
    defaults = SearchOptions()
    prune, final_sweep = (table.get(key, getattr(defaults, key)) for key in ("prune", "final_sweep"))
    for key, value in (("prune", prune), ("final_sweep", final_sweep)):
        if not isinstance(value, bool):
            raise SearchFileError(f"{where}: [search] {key} must be true or false, got {value!r}")
    keep_fraction = _number(table.get("keep_fraction", defaults.keep_fraction), "[search] keep_fraction", where)
    if not 0 < keep_fraction < 1:
        raise SearchFileError(
            f"{where}: [search] keep_fraction must lie in (0, 1) (the share of each generation's new "
            f"candidates evaluated fully), got {keep_fraction!r}"
        )
    cheap_max_iter = _integer(table.get("cheap_max_iter", defaults.cheap_max_iter), "[search] cheap_max_iter",
                              where, low=1)
    if prune and cheap_max_iter >= max_iter:
        raise SearchFileError(
            f"{where}: [search] cheap_max_iter {cheap_max_iter} must be smaller than the full evaluation's "
            f"[hmm] max_iter {max_iter}, or the cheap evaluation costs as much as the full one"
        )
    return SearchOptions(
        algorithm=_choice(table.get("algorithm", defaults.algorithm), "[search] algorithm", ALGORITHMS, where),
        population=_integer(table.get("population", defaults.population), "[search] population", where, low=2),
        generations=_integer(table.get("generations", defaults.generations), "[search] generations", where, low=1),
        time_limit=_optional(table, "time_limit", lambda v, k: _positive(v, k, where)),
        stagnation=_optional(table, "stagnation", lambda v, k: _integer(v, k, where, low=1)),
        prune=prune,
        keep_fraction=float(keep_fraction),
        cheap_max_iter=cheap_max_iter,
        final_sweep=final_sweep,
    )


def _genome(table: dict, max_states: int, where: str) -> GenomeSpace:
    check_keys(table, GENOME_KEYS, f"{where}: [genome]", SearchFileError)
    defaults = GenomeSpace()
    groups = table.get("groups")
    if groups is not None:
        groups = _unique_list(groups, "[genome] groups", where, str, "group names")
        if not groups:
            raise SearchFileError(f"{where}: [genome] groups must name at least one group")
    auto = table.get("auto_states", defaults.auto_states)
    if not isinstance(auto, bool):
        raise SearchFileError(f"{where}: [genome] auto_states must be true or false, got {auto!r}")
    topologies = _unique_list(
        table.get("topologies", list(defaults.topologies)), "[genome] topologies", where, str, "topology names"
    )
    for name in topologies:
        _choice(name, "[genome] topologies", TOPOLOGY_NAMES, where)
    thresholds = _unique_list(
        table.get("drop_thresholds", list(defaults.drop_thresholds)),
        "[genome] drop_thresholds", where, (int, float), "numbers",
    )
    for value in thresholds:
        if isinstance(value, bool) or not 0 <= value < 100:
            raise SearchFileError(
                f"{where}: [genome] drop_thresholds must be percentages in [0, 100), got {value!r}"
            )
    modes = _unique_list(
        table.get("drop_modes", list(defaults.drop_modes)), "[genome] drop_modes", where, str, "drop modes"
    )
    for mode in modes:
        _choice(mode, "[genome] drop_modes", DROP_MODES, where)
    covariances = _unique_list(
        table.get("covariances", list(defaults.covariances)), "[genome] covariances", where, str, "covariance types"
    )
    for covariance in covariances:
        _choice(covariance, "[genome] covariances", COVARIANCE_TYPES, where)
    for key, values in (("topologies", topologies), ("drop_thresholds", thresholds), ("drop_modes", modes),
                        ("covariances", covariances)):
        if not values:
            raise SearchFileError(f"{where}: [genome] {key} must not be empty")
    return GenomeSpace(
        groups=None if groups is None else tuple(groups),
        states=_state_range(table.get("states", list(defaults.states)), "[genome] states", max_states, where),
        auto_states=auto,
        topologies=tuple(topologies),
        drop_thresholds=tuple(float(v) for v in thresholds),
        drop_modes=tuple(modes),
        covariances=tuple(covariances),
    )


def _scorer(table: dict, where: str) -> tuple[dict, dict]:
    check_keys(table, SCORER_KEYS, f"{where}: [scorer]", SearchFileError)
    fields = {}
    if "level" in table:
        fields["level"] = _fraction(table["level"], "[scorer] level", where)
    if "margin" in table:
        fields["margin"] = _fraction(table["margin"], "[scorer] margin", where)
    if "min_dwell_s" in table:
        fields["min_dwell_s"] = _non_negative(table["min_dwell_s"], "[scorer] min_dwell_s", where)
    if "max_states" in table:
        fields["max_states"] = _integer(table["max_states"], "[scorer] max_states", where, low=2)
    if "folds" in table:
        fields["folds"] = _integer(table["folds"], "[scorer] folds", where, low=2)
    if "scored_folds" in table:
        fields["scored_folds"] = _integer(table["scored_folds"], "[scorer] scored_folds", where, low=1)
    if "interleave" in table:
        fields["interleave"] = _integer(table["interleave"], "[scorer] interleave", where, low=1)
    folds = fields.get("folds", Settings.folds)
    if fields.get("scored_folds", Settings.scored_folds) > folds:
        raise SearchFileError(f"{where}: [scorer] scored_folds must be at most folds ({folds}), "
                              f"got {fields['scored_folds']}")
    weights = table.get("weights", {})
    if not isinstance(weights, dict):
        raise SearchFileError(f"{where}: [scorer] weights must be a table of metric -> weight")
    check_keys(weights, DEFAULT_WEIGHTS, f"{where}: [scorer] weights", SearchFileError)
    weights = {name: _non_negative(w, f"[scorer] weights.{name}", where) for name, w in weights.items()}
    if not any({**Settings().weights, **weights}.values()):
        raise SearchFileError(f"{where}: [scorer] weights are all zero; give at least one metric a weight")
    return fields, weights


def _landscape(table: dict, max_states: int, where: str) -> LandscapeOptions:
    check_keys(table, LANDSCAPE_KEYS, f"{where}: [landscape]", SearchFileError)
    return LandscapeOptions(
        sample=_optional(table, "sample", lambda v, k: _integer(v, f"[landscape] {k}", where, low=1)),
        states=_optional(table, "states", lambda v, k: _state_range(v, f"[landscape] {k}", max_states, where)),
    )


def _engine_keywords(table: dict, engine: type, section: str, where: str) -> dict:
    """A table of ``engine`` constructor keywords; those the candidate sets are refused."""
    parameters = [p for p in inspect.signature(engine.__init__).parameters if p != "self"]
    check_keys(table, parameters, f"{where}: [{section}]", SearchFileError)
    for key in table:
        if key in SET_BY_CANDIDATE:
            raise SearchFileError(
                f"{where}: [{section}] {key} cannot be set here: it comes from {SET_BY_CANDIDATE[key]}"
            )
    with reported_as(SearchFileError, where):  # the engine's own constraints, at load: not in every worker
        validate_parameters(engine.parameter_constraints, table, prefix=f"[{section}] ")
    return dict(table)


def _preprocess(table: dict, where: str) -> dict:
    if "unit_vector" in table:
        raise SearchFileError(
            f"{where}: [preprocess] unit_vector cannot be overridden here: it belongs to the "
            "dataset's dataset.toml"
        )
    check_keys(table, PREPROCESS_OVERRIDES, f"{where}: [preprocess]", SearchFileError)
    with reported_as(SearchFileError, where):
        validate_parameters(Preprocessor.parameter_constraints, table, prefix="[preprocess] ")
    return dict(table)


# -- dataset ----------------------------------------------------------------------------
def _dataset_source(text: str, base: Path) -> str:
    """builtin:NAME as it is; a folder resolved against ``base`` (the search file's folder)."""
    if text.startswith(BUILTIN_PREFIX):
        return text
    return str((base / Path(text).expanduser()).resolve())


def _groups_of(spec: SearchSpec, dataset: Dataset) -> GenomeSpace:
    """The genome's groups checked against the dataset, in the dataset's order."""
    if spec.genome.groups is None:
        return replace(spec.genome, groups=tuple(dataset.group_names))
    for name in spec.genome.groups:
        if name not in dataset.groups:
            raise SearchFileError(
                f"{spec.path}: [genome] groups names '{name}', which dataset '{dataset.name}' does "
                f"not have{did_you_mean(name, dataset.groups)} (groups: {', '.join(dataset.groups)})"
            )
    return replace(spec.genome, groups=tuple(g for g in dataset.group_names if g in spec.genome.groups))


# -- values -----------------------------------------------------------------------------
def _optional(table: dict, key: str, check):
    """``check(value, key)`` of a key that may be left out (or given as "none")."""
    value = table.get(key)
    return None if value is None or value == "none" else check(value, key)


def _string(value, key: str, where: str) -> str:
    with reported_as(SearchFileError, where):
        value = check_string(value, key)
    if "\0" in value:
        raise SearchFileError(f"{where}: {key} must not contain a NUL character")
    return value


def _integer(value, key: str, where: str, low: int) -> int:
    with reported_as(SearchFileError, where):
        return check_int(value, key, low)


def _number(value, key: str, where: str) -> float:
    with reported_as(SearchFileError, where):
        return check_real(value, key)


def _positive(value, key: str, where: str) -> float:
    if _number(value, key, where) <= 0:
        raise SearchFileError(f"{where}: {key} must be > 0, got {value!r}")
    return float(value)


def _non_negative(value, key: str, where: str) -> float:
    if _number(value, key, where) < 0:
        raise SearchFileError(f"{where}: {key} must be >= 0, got {value!r}")
    return float(value)


def _fraction(value, key: str, where: str) -> float:
    if not 0 <= _number(value, key, where) <= 1:
        raise SearchFileError(f"{where}: {key} must lie in [0, 1], got {value!r}")
    return float(value)


def _choice(value, key: str, choices, where: str) -> str:
    if value not in choices:
        raise SearchFileError(
            f"{where}: {key}: {value!r} is not allowed{did_you_mean(str(value), choices)} "
            f"(expected one of {', '.join(choices)})"
        )
    return value


def _unique_list(value, key: str, where: str, kind, what: str) -> list:
    if not isinstance(value, list) or not all(isinstance(v, kind) for v in value):
        raise SearchFileError(f"{where}: {key} must be a list of {what}, got {value!r}")
    repeated = [v for i, v in enumerate(value) if v in value[:i]]
    if repeated:
        raise SearchFileError(f"{where}: {key} lists {repeated[0]!r} twice")
    return value


def _state_range(value, key: str, max_states: int, where: str) -> tuple[int, int]:
    if (
        not isinstance(value, list)
        or len(value) != 2
        or not all(isinstance(v, int) and not isinstance(v, bool) for v in value)
    ):
        raise SearchFileError(f"{where}: {key} must be two integers [min, max], got {value!r}")
    low, high = value
    if low < 2:
        raise SearchFileError(f"{where}: {key} minimum must be >= 2 (one state is no segmentation), got {low}")
    if low > high:
        raise SearchFileError(f"{where}: {key} minimum {low} is larger than its maximum {high}")
    if high > max_states:
        raise SearchFileError(
            f"{where}: {key} maximum {high} exceeds the scorer's max_states {max_states} "
            "(raise [scorer] max_states)"
        )
    return low, high
