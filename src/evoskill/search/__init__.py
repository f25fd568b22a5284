"""Search: the search file, and (to come) genome encoding, engines and the run store."""

from evoskill.search.config import (GenomeSpace, LandscapeOptions, SearchOptions, SearchSpec,
                                    load_search, parse_search, with_overrides)

__all__ = [
    "GenomeSpace", "LandscapeOptions", "SearchOptions", "SearchSpec", "load_search", "parse_search",
    "with_overrides",
]
