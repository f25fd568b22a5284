"""Clustering engines: fuzzy, possibilistic and competitive-agglomeration clustering (thesis 3.1.3-3.1.6).

Estimators follow scikit-learn conventions (hyper-parameters in ``__init__``, ``fit(X)``
returning ``self``, results in trailing-underscore attributes). Cluster validity indices live
in ``evoskill.cluster.validity``.
"""

from .fcm import FCM
from .pcm import PCM
from .rca import DROP_MODES, RCA

__all__ = ["DROP_MODES", "FCM", "PCM", "RCA"]
