"""The automaton's JSON document (docs/automaton.md): writing it, and reading it back validated.

Reading is strict: the format name and version must match, every key must be known and every
required key present, and every array must have the shape the rest of the document implies.
Each error names the file and the key.
"""

from __future__ import annotations

import json

from pathlib import Path

import numpy as np

from evoskill import candidate as candidates
from evoskill.candidate import AUTO, Candidate
from evoskill.errors import AutomatonError, EvoskillError
from evoskill.hmm import GaussianHMM, make_topology
from evoskill.preprocess import Preprocessor
from evoskill.suggest import check_keys
from evoskill.validation import check_real, check_string, reported_as

FORMAT = "evoskill-automaton"
SCHEMA_VERSION = 1
MAX_LENGTH = 10**7  # samples: a bound on the window and resampling sizes, far beyond any recording

TOP_KEYS = (
    "format version name candidate groups preprocess rate_hz hmm states qs classification "
    "training score settings provenance"
).split()
CANDIDATE_KEYS = ["groups", *(g.name for g in candidates.GENES)]
# Genes added after the first release, which older files lack: their value comes from the model.
LATER_CANDIDATE_KEYS = {"covariance": "covariance"}  # candidate key -> hmm key
HMM_KEYS = "n_states covariance n_mix topology min_covar emission_of startprob transmat weights means covars".split()
PREPROCESS_KEYS = "version columns unit_vector smoothing_window resample_length average_repetitions zscore mean scale".split()
QS_KEYS = "level margin min_dwell typical_visits".split()
CLASSIFICATION_KEYS = "threshold quantile margin".split()
TRAINING_KEYS = "dataset sequences".split()
SEQUENCE_KEYS = "name states".split()
SCORE_KEYS = "fitness metrics n_clusters failure".split()


def to_document(automaton) -> dict:
    """The automaton as plain JSON values (floats written with repr, so they read back exactly)."""
    model = automaton.model
    return {
        "format": FORMAT,
        "version": SCHEMA_VERSION,
        "name": automaton.name,
        "candidate": candidates.to_document(automaton.candidate),
        "groups": {name: list(columns) for name, columns in automaton.groups.items()},
        "preprocess": automaton.preprocessor.to_dict(),
        "rate_hz": list(automaton.rate_hz),
        "hmm": {
            "n_states": model.n_states,
            "covariance": model.covariance,
            "n_mix": model.n_mix,
            "topology": model.topology,
            "min_covar": model.min_covar,
            "emission_of": model.topology_.emission_of.tolist(),
            "startprob": model.startprob_.tolist(),
            "transmat": model.transmat_.tolist(),
            "weights": model.weights_.tolist(),
            "means": model.means_.tolist(),
            "covars": model.covars_.tolist(),
        },
        "states": list(automaton.state_names),
        "qs": {
            "level": automaton.level,
            "margin": automaton.margin,
            "min_dwell": automaton.min_dwell,
            "typical_visits": list(automaton.typical_visits),
        },
        "classification": dict(automaton.classification),
        "training": {
            "dataset": automaton.dataset,
            "sequences": [
                {"name": name, "states": states.tolist()} for name, states in automaton.sequences.items()
            ],
        },
        "score": {
            "fitness": automaton.fitness,
            "metrics": dict(automaton.metrics),
            "n_clusters": automaton.n_clusters,
            "failure": automaton.failure,
        },
        "settings": automaton.settings,
        "provenance": automaton.provenance,
    }


def dumps(automaton) -> str:
    return json.dumps(to_document(automaton), indent=1, allow_nan=False) + "\n"


def read_document(path) -> dict:
    """Parse the JSON file at ``path`` and check its format and version."""
    try:
        text = Path(path).read_text(encoding="utf-8")
    except FileNotFoundError:
        raise AutomatonError(f"automaton file {path} does not exist") from None
    except (OSError, UnicodeDecodeError) as error:
        raise AutomatonError(f"cannot read automaton file {path}: {error}") from None
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as error:
        raise AutomatonError(f"{path} is not valid JSON (line {error.lineno}, column {error.colno}): {error.msg}") from None
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        found = doc.get("format") if isinstance(doc, dict) else type(doc).__name__
        raise AutomatonError(f"{path} is not an evoskill automaton: expected \"format\": \"{FORMAT}\", found {found!r}")
    if doc.get("version") != SCHEMA_VERSION:
        raise AutomatonError(
            f"{path}: automaton schema version {doc.get('version')!r}; this evoskill reads version "
            f"{SCHEMA_VERSION} (export the automaton again with this evoskill)"
        )
    return doc


def fields_from_document(doc: dict, where: str) -> dict:
    """The Automaton's constructor arguments from a parsed document, every part validated."""
    _table(doc, TOP_KEYS, where, "")
    candidate = _candidate(doc["candidate"], _table(doc["hmm"], HMM_KEYS, where, "hmm"), where)
    preprocess = _preprocess(doc["preprocess"], where)
    try:
        preprocessor = Preprocessor.from_dict(preprocess)
    except (EvoskillError, TypeError, ValueError) as error:
        raise AutomatonError(f"{where}: preprocess: {error}") from None
    model = _model(doc["hmm"], len(preprocessor.columns), where)
    n_states = model.n_states
    names = doc["states"]
    if not _strings(names) or len(names) != n_states or len(set(names)) != n_states:
        raise AutomatonError(f"{where}: states must list {n_states} distinct names, got {names!r}")
    qs = _table(doc["qs"], QS_KEYS, where, "qs")
    _state_ids(qs["typical_visits"], n_states, where, "qs.typical_visits")
    training = _table(doc["training"], TRAINING_KEYS, where, "training")
    sequences = {}
    for index, entry in enumerate(_list(training["sequences"], where, "training.sequences")):
        entry = _table(entry, SEQUENCE_KEYS, where, f"training.sequences[{index}]")
        sequences[str(entry["name"])] = _state_ids(entry["states"], n_states, where, f"training.sequences[{index}].states")
    score = _table(doc["score"], SCORE_KEYS, where, "score")
    return {
        "name": _string(doc["name"], where, "name"),
        "candidate": candidate,
        "groups": _groups(doc["groups"], where),
        "preprocessor": preprocessor,
        "rate_hz": tuple(_number(r, where, "rate_hz") for r in _list(doc["rate_hz"], where, "rate_hz")),
        "model": model,
        "state_names": tuple(names),
        "level": _number(qs["level"], where, "qs.level"),
        "margin": _number(qs["margin"], where, "qs.margin"),
        "min_dwell": int(_number(qs["min_dwell"], where, "qs.min_dwell")),
        "typical_visits": tuple(int(s) for s in qs["typical_visits"]),
        "classification": {k: _number(v, where, f"classification.{k}") for k, v in
                           _table(doc["classification"], CLASSIFICATION_KEYS, where, "classification").items()},
        "dataset": _string(training["dataset"], where, "training.dataset"),
        "sequences": sequences,
        "fitness": _number(score["fitness"], where, "score.fitness"),
        "metrics": {str(k): _number(v, where, f"score.metrics.{k}") for k, v in _mapping(score["metrics"], where, "score.metrics").items()},
        "n_clusters": int(_number(score["n_clusters"], where, "score.n_clusters")),
        "failure": None if score["failure"] is None else _string(score["failure"], where, "score.failure"),
        "settings": _mapping(doc["settings"], where, "settings"),
        "provenance": _mapping(doc["provenance"], where, "provenance"),
    }


def _preprocess(table, where: str) -> dict:
    """Every key present with the type Preprocessor.from_dict takes as given: column names,
    integer sizes, true/false flags, finite means, finite positive scales."""
    table = _table(table, PREPROCESS_KEYS, where, "preprocess")
    if not _strings(table["columns"]) or not table["columns"]:
        raise AutomatonError(f"{where}: preprocess.columns must be a non-empty list of column names")
    for group, columns in _mapping(table["unit_vector"], where, "preprocess.unit_vector").items():
        if not _strings(columns) or not columns:
            raise AutomatonError(f"{where}: preprocess.unit_vector.{group} must be a non-empty list of column names")
    for flag in ("average_repetitions", "zscore"):
        if not isinstance(table[flag], bool):
            raise AutomatonError(f"{where}: preprocess.{flag} must be true or false, got {table[flag]!r}")
    window, length = table["smoothing_window"], table["resample_length"]
    if isinstance(window, bool) or not isinstance(window, int) or not 1 <= window <= MAX_LENGTH:
        raise AutomatonError(f"{where}: preprocess.smoothing_window must be an integer 1..{MAX_LENGTH}, got {window!r}")
    if length is not None and (isinstance(length, bool) or not isinstance(length, int) or not 2 <= length <= MAX_LENGTH):
        raise AutomatonError(f"{where}: preprocess.resample_length must be null or an integer 2..{MAX_LENGTH}, got {length!r}")
    for name in ("mean", "scale"):
        if table[name] is not None:
            values = [_number(v, where, f"preprocess.{name}") for v in _list(table[name], where, f"preprocess.{name}")]
            if name == "scale" and not all(v > 0 for v in values):
                raise AutomatonError(f"{where}: preprocess.scale must hold positive numbers")
    return table


def _candidate(table, hmm, where: str) -> Candidate:
    if isinstance(table, dict):
        table = {**{k: hmm.get(h) for k, h in LATER_CANDIDATE_KEYS.items()}, **table}
    table = _table(table, CANDIDATE_KEYS, where, "candidate")
    groups = table["groups"]
    if not _strings(groups) or not groups:
        raise AutomatonError(f"{where}: candidate.groups must be a non-empty list of group names, got {groups!r}")
    n_states = table["n_states"]
    if n_states != AUTO and (isinstance(n_states, bool) or not isinstance(n_states, int) or n_states < 1):
        raise AutomatonError(f"{where}: candidate.n_states must be a positive integer or \"{AUTO}\", got {n_states!r}")
    if table["covariance"] != hmm["covariance"]:
        raise AutomatonError(
            f"{where}: candidate.covariance is {table['covariance']!r}, but hmm.covariance is {hmm['covariance']!r}"
        )
    return Candidate(
        tuple(groups), n_states, _string(table["topology"], where, "candidate.topology"),
        _number(table["drop_threshold"], where, "candidate.drop_threshold"),
        _string(table["drop_mode"], where, "candidate.drop_mode"),
        _string(table["covariance"], where, "candidate.covariance"),
    )


def _groups(table, where: str) -> dict[str, tuple[str, ...]]:
    table = _mapping(table, where, "groups")
    for name, columns in table.items():
        if not _strings(columns) or not columns:
            raise AutomatonError(f"{where}: groups.{name} must be a non-empty list of column names, got {columns!r}")
    return {name: tuple(columns) for name, columns in table.items()}


def _model(table, n_features: int, where: str) -> GaussianHMM:
    table = _table(table, HMM_KEYS, where, "hmm")
    try:
        model = GaussianHMM(
            table["n_states"], covariance=table["covariance"], n_mix=table["n_mix"],
            topology=table["topology"], min_covar=table["min_covar"],
        )
        model.check_parameters()
        topology = make_topology(model.topology, model.n_states)
        model.startprob_, model.transmat_, model.weights_, model.means_, model.covars_ = (
            np.asarray(table[key], dtype=float) for key in ("startprob", "transmat", "weights", "means", "covars")
        )
    except (TypeError, ValueError) as error:
        raise AutomatonError(f"{where}: hmm: {error}") from None
    if table["emission_of"] != topology.emission_of.tolist():
        raise AutomatonError(
            f"{where}: hmm.emission_of is {table['emission_of']!r}, but the {topology.name} topology with "
            f"{model.n_states} states has {topology.emission_of.tolist()}"
        )
    if np.shape(model.means_)[-1:] != (n_features,):
        raise AutomatonError(
            f"{where}: hmm.means has shape {np.shape(model.means_)}; the preprocessing gives {n_features} features"
        )
    try:  # the model's own checks of every parameter (shapes, probabilities, covariances)
        model.score_sequences(np.zeros((1, n_features)))
    except ValueError as error:
        raise AutomatonError(f"{where}: hmm parameters are invalid: {error}") from None
    model.n_features_in_, model.topology_ = n_features, topology
    return model


def _table(value, keys, where: str, name: str) -> dict:
    label = f"{where}: {name}" if name else where
    if not isinstance(value, dict):
        raise AutomatonError(f"{label} must be a JSON object, got {type(value).__name__}")
    check_keys(value, keys, label, AutomatonError)
    missing = [k for k in keys if k not in value]
    if missing:
        raise AutomatonError(f"{label}: missing key '{missing[0]}' (required keys: {', '.join(keys)})")
    return value


def _mapping(value, where: str, name: str) -> dict:
    if not isinstance(value, dict):
        raise AutomatonError(f"{where}: {name} must be a JSON object, got {type(value).__name__}")
    return value


def _list(value, where: str, name: str) -> list:
    if not isinstance(value, list):
        raise AutomatonError(f"{where}: {name} must be a JSON list, got {type(value).__name__}")
    return value


def _strings(value) -> bool:
    return isinstance(value, list) and all(isinstance(v, str) for v in value)


def _string(value, where: str, name: str) -> str:
    with reported_as(AutomatonError, where):
        return check_string(value, name)


def _number(value, where: str, name: str) -> float:
    with reported_as(AutomatonError, where):
        check_real(value, name)
    return value  # as written: the document reads back to the same bytes


def _state_ids(value, n_states: int, where: str, name: str) -> np.ndarray:
    ids = _list(value, where, name)
    if not all(isinstance(s, int) and not isinstance(s, bool) and 0 <= s < n_states for s in ids):
        raise AutomatonError(f"{where}: {name} must hold state ids 0..{n_states - 1}")
    return np.array(ids, dtype=np.int64)
