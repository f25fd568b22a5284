"""HMM engine: Baum-Welch Gaussian HMMs with topologies, Viterbi and classification.

Thesis 3.1.7 and 4.8; Rabiner (1989) for the recursions.
"""

from .emissions import COVARIANCE_TYPES
from .classify import Classification, calibrate_threshold, choose, classify, per_sample_loglik
from .model import GaussianHMM
from .topology import (TOPOLOGY_NAMES, Topology, bakis, cyclic, ergodic, from_mask, left_right,
                       make_topology, symmetric)

__all__ = [
    "COVARIANCE_TYPES", "Classification", "GaussianHMM", "Topology", "TOPOLOGY_NAMES", "bakis", "calibrate_threshold", "choose", "classify",
    "cyclic", "ergodic", "from_mask", "left_right", "make_topology", "per_sample_loglik",
    "symmetric",
]
