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


class PreprocessError(EvoskillError):
    """Preprocessing settings or a saved pipeline are malformed, or recordings do not fit them."""


class RunFolderError(EvoskillError):
    """A run folder is missing, damaged, busy, or belongs to another search file."""


class CheckpointError(EvoskillError):
    """No usable checkpoint: the message says which file and why."""
