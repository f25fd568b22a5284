"""Search: the search file, the genome and its engines, parallel evaluation, the run folder."""

from evoskill.search.config import LandscapeOptions, SearchOptions, SearchSpec, load_search, parse_search, with_overrides
from evoskill.search.genome import GenomeSpace

__all__ = [
    "GenomeSpace", "LandscapeOptions", "SearchOptions", "SearchSpec", "load_search", "parse_search",
    "with_overrides",
]
