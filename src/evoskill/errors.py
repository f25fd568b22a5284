"""Exceptions that carry a message meant for the user."""


class EvoskillError(Exception):
    """Base class: the message says what was wrong and where."""


class DatasetError(EvoskillError, ValueError):
    """A dataset folder, its dataset.toml or one of its recordings is malformed."""


class DatasetWarning(UserWarning):
    """Something in a dataset is usable but suspicious (a constant channel, say)."""


class SearchFileError(EvoskillError, ValueError):
    """A search file (TOML in searches/) is malformed or does not fit its dataset."""


class AutomatonError(EvoskillError, ValueError):
    """An automaton file is malformed, or recordings do not fit the automaton."""
