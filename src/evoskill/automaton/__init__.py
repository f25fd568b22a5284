"""The exported QS automaton: build, save, load (a versioned JSON schema), decode, DOT."""

from evoskill.automaton.decode import Decoding
from evoskill.automaton.model import Automaton, build
from evoskill.automaton.schema import SCHEMA_VERSION

__all__ = ["SCHEMA_VERSION", "Automaton", "Decoding", "build"]
