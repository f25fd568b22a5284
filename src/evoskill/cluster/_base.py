"""What the prototype-based estimators share: prediction from the fitted prototypes."""

import numpy as np
from sklearn.base import BaseEstimator, ClusterMixin
from sklearn.utils.validation import check_is_fitted

from ._checks import check_features_match
from ._distances import squared_distances


class PrototypeClustering(ClusterMixin, BaseEstimator):
    """Base of FCM, PCM and RCA (as scikit-learn's ``_BaseKMeans`` is of its k-means).

    A subclass fits ``centers_``, ``norm_factors_`` and ``n_features_in_`` and says how
    squared distances to the prototypes become memberships (``_memberships``).
    """

    def predict_memberships(self, X):
        """Memberships of new samples to the fitted prototypes, (n_samples, n_clusters)."""
        check_is_fitted(self, "centers_")
        X = check_features_match(self, X)
        d2 = squared_distances(X, self.centers_, self.norm_factors_)
        return np.ascontiguousarray(self._memberships(d2).T)

    def predict(self, X):
        """Index of the prototype each new sample belongs to most."""
        return self.predict_memberships(X).argmax(axis=1)

    def _memberships(self, d2):
        """Cluster-major memberships (n_clusters, n_samples) from squared distances."""
        raise NotImplementedError
