"""Transition structures of an HMM as boolean masks (thesis 3.1.7, 4.8.1).

A topology says which transitions and start states are allowed.  Baum-Welch preserves the
zeros of the initial transition matrix (the re-estimate of a_ij is proportional to a_ij,
Rabiner 1989 eq. 40b), so a mask fixed at initialisation holds for the whole fit.

Hidden positions and emission states are distinguished so that emissions can be tied: the
``symmetric`` (reach/retract) topology is a left-right chain of ``2n - 1`` hidden positions whose
second half revisits the first half's ``n`` emission states in reverse, ``0 1 .. n-1 .. 1 0``.
For every other topology the hidden positions *are* the emission states.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from evoskill.validation import check_int

TOPOLOGY_NAMES = ("ergodic", "left-right", "bakis", "cyclic", "symmetric")
MAX_STATES = 1000  # far beyond any skill model; guards the n x n masks against absurd sizes


@dataclass(frozen=True, eq=False)
class Topology:
    """Allowed structure of a model.

    Attributes
    ----------
    name : str
    transitions : bool array (n_hidden, n_hidden)
        ``transitions[i, j]`` allows the move from hidden position i to j.
    start : bool array (n_hidden,)
        Hidden positions a sequence may start in.
    emission_of : int array (n_hidden,)
        Emission state used by each hidden position (tied emissions when not one-to-one).
    chain_order : {"forward", "mirror", None}
        How the hidden positions follow time in a typical sequence: ``"forward"`` (position
        grows with time), ``"mirror"`` (out to the middle of the sequence and back), ``None``
        (no order, e.g. ergodic).  Used to put initial means in chain order and to require
        training sequences long enough to run through the chain.
    """

    name: str
    transitions: np.ndarray
    start: np.ndarray
    emission_of: np.ndarray
    chain_order: str | None = None

    def __post_init__(self):
        transitions = np.asarray(self.transitions, dtype=bool)
        start = np.asarray(self.start, dtype=bool)
        emission_of = np.asarray(self.emission_of, dtype=np.intp)
        n = transitions.shape[0]
        if transitions.shape != (n, n) or n == 0:
            raise ValueError(f"transition mask must be square and non-empty, got shape "
                             f"{transitions.shape}")
        if start.shape != (n,) or emission_of.shape != (n,):
            raise ValueError("start mask and emission map need one entry per hidden position")
        if not start.any():
            raise ValueError("the topology allows no start state")
        dead = np.flatnonzero(~transitions.any(axis=1))
        if dead.size:
            raise ValueError(f"hidden position(s) {dead.tolist()} have no allowed transition; "
                             "every row of the mask needs at least one True")
        n_emission = emission_of.max() + 1
        if emission_of.min() < 0 or np.unique(emission_of).size != n_emission:
            raise ValueError("emission_of must use every emission state 0..n_emission-1")
        for name, value in (("transitions", transitions), ("start", start),
                            ("emission_of", emission_of)):
            value.setflags(write=False)
            object.__setattr__(self, name, value)

    @property
    def n_hidden(self) -> int:
        return self.transitions.shape[0]

    @property
    def n_emission(self) -> int:
        return int(self.emission_of.max()) + 1

    @property
    def tied(self) -> bool:
        """True when several hidden positions share an emission state."""
        return self.n_emission != self.n_hidden

    @property
    def min_length(self) -> int:
        """Shortest training sequence: one that can reach the chain's last position.

        1 for topologies without a chain order.
        """
        if self.chain_order is None:
            return 1
        reached = self.start.copy()
        for steps in range(1, self.n_hidden + 1):
            if reached[-1]:
                return steps
            reached = reached | (reached @ self.transitions)
        raise ValueError(f"the last position of the {self.name!r} chain cannot be reached")


def ergodic(n_states: int) -> Topology:
    """Every transition and every start state allowed (the thesis' default model)."""
    n = _check_n(n_states)
    return Topology("ergodic", np.ones((n, n), bool), np.ones(n, bool), np.arange(n))


def left_right(n_states: int) -> Topology:
    """Stay or move to the next state; start in state 0."""
    return _chain("left-right", n_states, skips=(1,))


def bakis(n_states: int) -> Topology:
    """Left-right that may also skip one state."""
    return _chain("bakis", n_states, skips=(1, 2))


def cyclic(n_states: int) -> Topology:
    """Left-right whose last state may return to the first (repeated cycles)."""
    topology = _chain("cyclic", n_states, skips=(1,))
    transitions = topology.transitions.copy()
    transitions[-1, 0] = True
    return Topology("cyclic", transitions, topology.start, topology.emission_of, "forward")


def symmetric(n_states: int) -> Topology:
    """Reach/retract chain: ``n_states`` emission states visited ``0 .. n-1 .. 0``.

    The hidden chain has ``2 * n_states - 1`` positions; position h emits state
    ``min(h, 2 * n_states - 2 - h)``.
    """
    n = _check_n(n_states)
    n_hidden = 2 * n - 1
    chain = _chain("symmetric", n_hidden, skips=(1,))
    positions = np.arange(n_hidden)
    emission_of = np.minimum(positions, n_hidden - 1 - positions)
    return Topology("symmetric", chain.transitions, chain.start, emission_of, "mirror")


def from_mask(mask, start=None) -> Topology:
    """A user-given boolean transition mask; start anywhere unless ``start`` is given."""
    mask = np.asarray(mask)
    if mask.ndim != 2 or mask.dtype != bool:
        raise ValueError("a topology mask must be a 2-D boolean array")
    n = mask.shape[0]
    start = np.ones(n, bool) if start is None else np.asarray(start, dtype=bool)
    return Topology("mask", mask, start, np.arange(n))


_BUILDERS = {"ergodic": ergodic, "left-right": left_right, "bakis": bakis, "cyclic": cyclic,
             "symmetric": symmetric}


def make_topology(spec, n_states: int) -> Topology:
    """Resolve a topology given by name, boolean mask or :class:`Topology`.

    A mask or Topology must have ``n_states`` emission states.
    """
    if isinstance(spec, str):
        if spec not in _BUILDERS:
            raise ValueError(f"unknown topology {spec!r}; expected one of {TOPOLOGY_NAMES}, "
                             "a boolean mask or a Topology")
        return _BUILDERS[spec](n_states)
    topology = spec if isinstance(spec, Topology) else from_mask(spec)
    if topology.n_emission != n_states:
        raise ValueError(f"the topology has {topology.n_emission} emission states but "
                         f"n_states={n_states}")
    return topology


def _chain(name: str, n_states: int, skips) -> Topology:
    n = _check_n(n_states)
    transitions = np.eye(n, dtype=bool)
    for skip in skips:
        transitions |= np.eye(n, k=skip, dtype=bool)
    start = np.zeros(n, bool)
    start[0] = True
    return Topology(name, transitions, start, np.arange(n), "forward")


def _check_n(n_states) -> int:
    """A positive state count of at most MAX_STATES, checked before an n x n mask is allocated."""
    n = check_int(n_states, "n_states", 1)
    if n > MAX_STATES:
        raise ValueError(f"n_states must be at most {MAX_STATES}, got {n}")
    return n
