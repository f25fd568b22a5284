"""Numbers against hmmlearn (scaling implementation) from identical parameters."""

import numpy as np
import pytest
from hmmlearn import hmm

from evoskill.hmm import GaussianHMM

from .conftest import sample

pytestmark = pytest.mark.usefixtures("backend")

N_STATES, N_FEATURES = 4, 3
LENGTHS = [50, 80, 33, 61]


def random_parameters(covariance, seed):
    rng = np.random.default_rng(seed)
    startprob = rng.dirichlet(np.ones(N_STATES))
    transmat = rng.dirichlet(np.full(N_STATES, 3.0), size=N_STATES)
    means = rng.normal(size=(N_STATES, N_FEATURES)) * 3
    if covariance == "diag":
        covars = rng.uniform(0.5, 2.0, size=(N_STATES, N_FEATURES))
    elif covariance == "spherical":
        covars = rng.uniform(0.5, 2.0, size=N_STATES)
    else:
        factor = rng.normal(size=(N_STATES, N_FEATURES, N_FEATURES))
        covars = factor @ factor.transpose(0, 2, 1) + np.eye(N_FEATURES)
    return startprob, transmat, means, covars


def data(seed=3):
    rng = np.random.default_rng(seed)
    centres = rng.normal(size=(N_STATES, N_FEATURES)) * 3
    n = sum(LENGTHS)
    return centres[rng.integers(N_STATES, size=n)] + rng.normal(size=(n, N_FEATURES))


def reference(params, covariance, n_iter=1):
    model = hmm.GaussianHMM(N_STATES, covariance_type=covariance, implementation="scaling",
                            init_params="", params="stmc", n_iter=n_iter, tol=-np.inf,
                            covars_prior=0.0,
                            covars_weight=0.0 if covariance == "full" else 1.0)
    model.startprob_, model.transmat_, model.means_, model.covars_ = params
    return model


def ours(params, covariance):
    # min_covar far below every eigenvalue here, so the floor is inactive, as in hmmlearn.
    model = GaussianHMM(N_STATES, covariance=covariance, max_iter=1, tol=None, min_covar=1e-8,
                        warm_start=True)
    model.startprob_, model.transmat_, model.means_, model.covars_ = params
    return model


def fitted_covars(model, covariance):
    """hmmlearn's covariances in evoskill's compact form."""
    if covariance == "spherical":  # hmmlearn keeps the variance tiled over features
        return np.asarray(model._covars_).reshape(N_STATES, -1)[:, 0]
    full = model.covars_
    return full if covariance == "full" else np.diagonal(full, axis1=1, axis2=2)


@pytest.mark.parametrize("covariance", ["diag", "full", "spherical"])
@pytest.mark.parametrize("seed", [0, 1])
def test_e_step_loglik_posteriors_and_viterbi_match_hmmlearn(covariance, seed):
    params = random_parameters(covariance, seed)
    X = data()
    ref, model = reference(params, covariance), ours(params, covariance)
    ref_loglik, ref_post = ref.score_samples(X, LENGTHS)
    loglik, post = model.score_samples(X, LENGTHS)
    assert abs(loglik - ref_loglik) <= 1e-8 * abs(ref_loglik)
    assert model.score(X, LENGTHS) == pytest.approx(ref_loglik, rel=1e-8)
    np.testing.assert_allclose(post, ref_post, atol=1e-9)
    ref_logprob, ref_path = ref.decode(X, LENGTHS)
    logprob, path = model.decode(X, LENGTHS)
    np.testing.assert_array_equal(path, ref_path)
    assert logprob == pytest.approx(ref_logprob, rel=1e-10)


@pytest.mark.parametrize("covariance", ["diag", "full", "spherical"])
def test_one_baum_welch_iteration_matches_hmmlearn(covariance):
    params = random_parameters(covariance, 5)
    X = data()
    ref = reference(params, covariance).fit(X, LENGTHS)
    model = ours(params, covariance).fit(X, LENGTHS)
    assert model.n_iter_ == 1
    assert model.history_[0] == pytest.approx(ref.monitor_.history[0], rel=1e-8)
    np.testing.assert_allclose(model.startprob_, ref.startprob_, atol=1e-6)
    np.testing.assert_allclose(model.transmat_, ref.transmat_, atol=1e-6)
    np.testing.assert_allclose(model.means_, ref.means_, atol=1e-6)
    np.testing.assert_allclose(model.covars_, fitted_covars(ref, covariance),
                               atol=1e-6)


def test_thirty_iterations_track_hmmlearn():
    truth = random_parameters("diag", 2)
    X, _, _ = sample(*truth, lengths=LENGTHS, seed=4)
    startprob, transmat, means, covars = truth
    params = (np.full(N_STATES, 1 / N_STATES), np.full((N_STATES, N_STATES), 1 / N_STATES),
              means + 0.7, covars * 2)
    ref = reference(params, "diag", n_iter=30).fit(X, LENGTHS)
    model = ours(params, "diag")
    model.max_iter = 30
    model.fit(X, LENGTHS)
    np.testing.assert_allclose(model.history_, list(ref.monitor_.history), rtol=1e-8)
    np.testing.assert_allclose(model.means_, ref.means_, atol=1e-6)
