"""The candidate and its genes: the one place that lists what a search evolves.

A candidate is a group subset plus one value per gene of :data:`GENES`. Everything that
spells out the fields derives from that list: the key (cache key and seed material), the
genome encoding (evoskill.search.genome), the grid of the exhaustive engine
(evoskill.search.landscape), the CSV columns of evaluations.csv and landscape.csv, the
automaton's ``candidate`` object, and the engine keywords a search file may not set.

To add a gene: a field of :class:`Candidate`, a :class:`Gene` in :data:`GENES`, the
``[genome]`` list that bounds it (evoskill.search.config) and the code that uses it.
A gene added after the first release has ``keyed=False`` at its default: its default value
is left out of the key, and while the search file allows only one value it is left out of
the genome, so the keys, genomes, checkpoints and random draws of existing runs stay valid.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, fields

AUTO = "auto"


@dataclass(frozen=True)
class Candidate:
    """What the search evolves: a group subset, the state count (or "auto"), the topology,
    RCA's drop rule and the HMM's covariance type."""

    groups: tuple[str, ...]
    n_states: int | str = AUTO
    topology: str = "ergodic"
    drop_threshold: float = 2.0
    drop_mode: str = "harsh"
    covariance: str = "diag"

    def key(self) -> str:
        """Canonical text of the candidate: cache key, seed material, CSV column."""
        text = (
            f"{'+'.join(self.groups)}|states={self.n_states}|topology={self.topology}"
            f"|drop={self.drop_threshold:g}/{self.drop_mode}"
        )
        for gene in GENES:
            value = getattr(self, gene.name)
            if not gene.keyed and value != gene.default:
                text += f"|{gene.name}={value}"
        return text


def _states(text: str) -> int | str:
    return text if text == AUTO else int(text)


@dataclass(frozen=True)
class Gene:
    """One evolvable field of :class:`Candidate`.

    ``options`` is the attribute of evoskill.search.genome.GenomeSpace that lists its
    values, ``bound`` the search-file key that sets them; ``column`` its CSV column;
    ``parse`` reads a CSV cell back; ``keyed``: part of the original key format (False: the
    key names it only when it is not the default).
    """

    name: str
    options: str
    bound: str
    column: str
    parse: Callable[[str], object] = str
    keyed: bool = True

    @property
    def default(self):
        return _DEFAULTS[self.name]

    def text(self, value) -> str:
        return repr(value) if isinstance(value, float) else str(value)


# Order matters: it is the genome's gene order and the grid's radix order (the last varies fastest).
GENES = (
    Gene("n_states", "state_values", "[genome] states", "states", _states),
    Gene("topology", "topologies", "[genome] topologies", "topology"),
    Gene("drop_threshold", "drop_thresholds", "[genome] drop_thresholds", "drop_threshold", float),
    Gene("drop_mode", "drop_modes", "[genome] drop_modes", "drop_mode"),
    Gene("covariance", "covariances", "[genome] covariances", "covariance", keyed=False),
)
_DEFAULTS = {f.name: f.default for f in fields(Candidate) if f.name != "groups"}
assert list(_DEFAULTS) == [g.name for g in GENES], "every Candidate field but groups is a gene"

CANDIDATE_COLUMNS = ("key", "groups", "n_groups", *(g.column for g in GENES))


def options(space, gene: Gene) -> tuple:
    """The values ``space`` (a GenomeSpace) allows for ``gene``."""
    value = getattr(space, gene.options)
    return tuple(value() if callable(value) else value)


def encoded(space, gene: Gene) -> bool:
    """Whether ``gene`` has a place in the genome of ``space`` (see the module docstring)."""
    return gene.keyed or len(options(space, gene)) > 1


def to_row(candidate: Candidate) -> dict[str, str]:
    """The candidate's CSV cells, by column (floats in their exact shortest form)."""
    row = {"key": candidate.key(), "groups": "+".join(candidate.groups), "n_groups": str(len(candidate.groups))}
    for gene in GENES:
        row[gene.column] = gene.text(getattr(candidate, gene.name))
    return row


def from_row(row: Mapping[str, str]) -> Candidate:
    """The candidate of a CSV row; a gene without a column (an older file) takes its default."""
    values = {g.name: g.parse(row[g.column]) for g in GENES if row.get(g.column) not in (None, "")}
    return Candidate(groups=tuple(row["groups"].split("+")), **values)


def to_document(candidate: Candidate) -> dict:
    """The candidate as plain JSON values."""
    return {"groups": list(candidate.groups), **{g.name: getattr(candidate, g.name) for g in GENES}}
