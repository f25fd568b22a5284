"""The estimators pass scikit-learn's own estimator checks (input validation, cloning,
get_params/set_params, determinism, n_features_in_, ...)."""

from sklearn.utils.estimator_checks import parametrize_with_checks

from evoskill.cluster import FCM, PCM, RCA


@parametrize_with_checks([
    FCM(n_clusters=2, random_state=0),
    FCM(n_clusters=2, metric="gk", random_state=0),
    PCM(n_clusters=2, random_state=0),
    PCM(n_clusters=2, mode="extract", random_state=0),
    RCA(max_clusters=4, random_state=0),
])
def test_scikit_learn_estimator_checks(estimator, check):
    check(estimator)
