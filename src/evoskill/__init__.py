"""evoskill: evolve qualitative-state skill automata from robot demonstration recordings."""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("evoskill")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0.0.0+unknown"
