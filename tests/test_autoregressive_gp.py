"""The autoregressive multi-fidelity GP: its likelihood (numpy and JAX), its fit, its predictions
against a hand-built nested GP, trust and distrust of a lower rung, and the planner's view."""

import numpy as np
import pytest

from mfrl.config import GPConfig
from mfrl.core import ACTIONS, Rewards
from mfrl.dynamics import features
from mfrl.dynamics_ar import ARRungModel, ARVelocityModels
from mfrl.gp import RBF, AutoregressiveGP
from mfrl.gp.ar_lml import rung_lml
from mfrl.world.grid import OccupancyGrid

GRID = OccupancyGrid.empty((-3.5, -3.5, 3.5, 3.5), 1.0)  # 7 x 7 cells, centres -3..3


def random_rung(n: int, seed: int, d: int = 4, m: int = 2):
    rng = np.random.default_rng(seed)
    X = rng.uniform(-3, 3, (n, d))
    return X, rng.normal(size=(n, m)), rng.normal(size=(n, m)), rng


def random_params(rng, d: int = 4) -> np.ndarray:
    return np.concatenate(
        [[rng.uniform(0, 1.5)], rng.uniform(-0.5, 0.7, d), [rng.uniform(-1, 1)], [np.log(0.05)]]
    )


# --- the rung likelihood ---------------------------------------------------------------------
@pytest.mark.parametrize("n", [1, 7, 64, 65, 150])
def test_numpy_gradient_matches_finite_differences(n):
    X, Y, M, rng = random_rung(n, seed=n)
    p = random_params(rng)
    _, grad = rung_lml(p, X, Y, M)
    h = 1e-6
    for j in range(len(p)):
        e = np.zeros_like(p)
        e[j] = h
        fd = (rung_lml(p + e, X, Y, M, False) - rung_lml(p - e, X, Y, M, False)) / (2 * h)
        assert fd == pytest.approx(grad[j], rel=1e-5, abs=1e-6)


@pytest.mark.parametrize("n", [1, 7, 64, 65, 150])
def test_jax_and_numpy_likelihoods_agree_in_padded_buffers(n):
    pytest.importorskip("jax")
    from mfrl.gp.ar_lml_jax import capacity, pad, rung_lml_jax

    X, Y, M, rng = random_rung(n, seed=100 + n)
    for _ in range(2):
        p = random_params(rng)
        lml, grad = rung_lml(p, X, Y, M)
        for cap in (capacity(n), 2 * capacity(n)):  # the smallest buffer and a roomier one
            lml_j, grad_j = rung_lml_jax(p, *pad(X, Y, M, cap))
            assert lml_j == pytest.approx(lml, rel=1e-6)
            np.testing.assert_allclose(grad_j, grad, rtol=1e-6, atol=1e-9 * np.abs(grad).max())


def test_jax_likelihood_leaves_the_default_precision_alone():
    """Float64 is switched on only inside the call: JAX's default dtype is unchanged after."""
    jax = pytest.importorskip("jax")
    from mfrl.gp.ar_lml_jax import rung_lml_jax

    X, Y, M, rng = random_rung(10, seed=3)
    rung_lml_jax(random_params(rng), X, Y, M)
    assert jax.numpy.ones(1).dtype == np.float32
    assert np.ones(1).dtype == np.float64


def test_jax_backend_fits_like_the_numpy_backend():
    pytest.importorskip("jax")
    fits = []
    for backend in ("numpy", "jax"):
        gp = two_fidelity_model(0.6, backend=backend, restarts=0)
        fits.append([gp.params(i) for i in range(2)])
    np.testing.assert_allclose(fits[0], fits[1], rtol=1e-4, atol=1e-4)


# --- fitting rho -----------------------------------------------------------------------------
def f_low(X: np.ndarray) -> np.ndarray:
    return (np.sin(1.3 * X[:, 0]) + 0.5 * np.cos(0.9 * X[:, 1]))[:, None]


def two_fidelity_model(rho: float, *, backend: str = "numpy", restarts: int = 1):
    """Rung 0 sees ``f_0``, rung 1 (nested, fewer points) ``rho f_0 + delta`` with a small,
    smooth ``delta``; both rungs fitted."""
    rng = np.random.default_rng(7)
    X0 = rng.uniform(-3, 3, (120, 2))
    X1 = X0[:40]
    y0 = f_low(X0) + rng.normal(0, 0.01, (120, 1))
    y1 = rho * f_low(X1) + 0.1 * np.sin(0.5 * X1[:, :1]) + rng.normal(0, 0.01, (40, 1))
    bounds = np.log([[0.1, 10.0], [0.1, 10.0], [1e-4, 10.0], [1e-6, 1.0]])
    gp = AutoregressiveGP(
        [RBF([1.0, 1.0], 1.0), RBF([1.0, 1.0], 0.1)],
        [1e-2, 1e-2],
        [bounds, bounds],
        d=2,
        m=1,
        rho=1.0,
        rho_bounds=(0.0, 1.5),
        refit="never",
        restarts=restarts,
        backend=backend,
    )
    gp.add(0, X0, y0)
    gp.fit_rung(0)
    gp.add(1, X1, y1)
    gp.fit_rung(1)
    return gp


@pytest.mark.parametrize("rho", [0.4, 1.2])
def test_fitted_rho_recovers_the_true_rho(rho):
    gp = two_fidelity_model(rho)
    assert gp.rho(1) == pytest.approx(rho, abs=0.05)
    # ... and the top rung predicts rho f_0 + delta where it has no sample of its own.
    Xq = np.random.default_rng(1).uniform(-2.5, 2.5, (50, 2))
    truth = rho * f_low(Xq) + 0.1 * np.sin(0.5 * Xq[:, :1])
    assert np.max(np.abs(gp.mean(1, Xq) - truth)) < 0.1


# --- predictions against a hand-built nested GP ------------------------------------------------
def sklearn_gp(kernel: RBF, noise: float, X, Y):
    from sklearn.gaussian_process import GaussianProcessRegressor
    from sklearn.gaussian_process import kernels as sk

    k = sk.ConstantKernel(kernel.signal_var, "fixed") * sk.RBF(kernel.length_scales, "fixed")
    return GaussianProcessRegressor(k, alpha=noise, optimizer=None).fit(X, Y)


@pytest.mark.parametrize("rhos", [(1.0, 1.0), (0.7, 1.3)])
def test_fixed_hyperparameters_give_the_nested_gp_of_the_residuals(rhos):
    """Three rungs with fixed kernels: rung ``i``'s GP is fitted on ``y - rho_i mu_{i-1}``; the
    mean is ``rho_i mu_{i-1} + mu_delta_i``, the variance ``rho_i^2 var_{i-1} + var_delta_i``.
    Samples arrive interleaved, so lower rungs learn after the upper ones (retargeting)."""
    rng = np.random.default_rng(0)
    kernels = [RBF([1.0, 0.8, 0.5, 0.5], 1.0), RBF([0.7, 1.2, 0.5, 0.4], 0.3), RBF(0.9, 0.2)]
    noises = [1e-2, 5e-3, 2e-2]
    bounds = [np.zeros((6, 2))] * 3
    gp = AutoregressiveGP(kernels, noises, bounds, d=4, m=2, rho=1.0, optimize=False)
    gp._rho[1:] = list(rhos)
    data = {i: ([], []) for i in range(3)}
    for rung in rng.choice(3, 60, p=[0.5, 0.3, 0.2]):
        x = np.append(rng.uniform(-3, 3, 2), ACTIONS[rng.integers(4)])
        y = rng.normal(size=2) * 0.3 + [0.0, float(rung == 2)]
        gp.add(int(rung), x, y)
        data[int(rung)][0].append(x)
        data[int(rung)][1].append(y)
    Xq = features(rng.uniform(-3, 3, (30, 2)), rng.integers(4, size=30))
    rho = [0.0, *rhos]
    mu_prev = lambda X: np.zeros((len(X), 2))  # noqa: E731
    var_prev = lambda X: np.zeros(len(X))  # noqa: E731
    for i in range(3):
        X, Y = np.array(data[i][0]), np.array(data[i][1])
        sk = sklearn_gp(kernels[i], noises[i], X, Y - rho[i] * mu_prev(X))

        def mu_i(Q, sk=sk, r=rho[i], prev=mu_prev):
            return r * prev(Q) + sk.predict(Q)

        def var_i(Q, sk=sk, r=rho[i], prev=var_prev):
            return r * r * prev(Q) + sk.predict(Q, return_std=True)[1][:, 0] ** 2

        mean, var = gp.predict(i, Xq)
        np.testing.assert_allclose(mean, mu_i(Xq), atol=1e-8)
        np.testing.assert_allclose(gp.mean(i, Xq), mu_i(Xq), atol=1e-8)
        np.testing.assert_allclose(var, var_i(Xq), atol=1e-8)
        mu_prev, var_prev = mu_i, var_i


# --- trusting and distrusting the rung below ---------------------------------------------------
def ladder_model(**kw) -> ARVelocityModels:
    """Rung 0 has flown every state-action of GRID twice: everything is free."""
    m = ARVelocityModels(GPConfig(), 2, **kw)
    rng = np.random.default_rng(0)
    for _ in range(2):
        for c in GRID.centres():
            for a in range(4):
                m.add(0, c, a, c + ACTIONS[a] + rng.normal(0, 0.01, 2), dt=1.0, speed=1.0)
    return m


TOP = [((-2.0, 1.0), 0), ((2.0, -2.0), 1), ((1.0, 2.0), 2), ((-3.0, -1.0), 3), ((0.0, -3.0), 0)]
DOOR = (np.array([0.0, 0.0]), 2)  # free in rung 0, blocked in rung 1


def agreeing_top_samples(m: ARVelocityModels) -> None:
    rng = np.random.default_rng(1)
    for c, a in TOP * 2:
        c = np.array(c)
        m.add(1, c, a, c + ACTIONS[a] + rng.normal(0, 0.01, 2), dt=1.0, speed=1.0)
    m.refit(1)


def top_unsampled_variance(m: ARVelocityModels) -> np.ndarray:
    sampled = {(c, a) for c, a in TOP} | {(tuple(DOOR[0]), DOOR[1])}
    return np.array(
        [
            m.variance(1, c, a)
            for c in GRID.centres()
            for a in range(4)
            if (tuple(c), a) not in sampled
        ]
    )


def test_a_lower_rung_that_agrees_is_trusted():
    m = ladder_model()
    prior = top_unsampled_variance(m)
    agreeing_top_samples(m)
    trusted = top_unsampled_variance(m)
    assert np.all(prior >= 0.5)  # before any top sample: the discrepancy's prior (1.0)
    assert trusted.max() < 0.01  # a tenth of psi (0.1): planned on the lower rung's samples
    assert m.model.kernel(1).signal_var < 0.01


def test_a_contradicted_lower_rung_is_distrusted_and_the_top_sample_wins():
    m = ladder_model()
    agreeing_top_samples(m)
    before = top_unsampled_variance(m)
    c, a = DOOR
    m.add(1, c, a, c, dt=1.0, speed=1.0)  # blocked
    m.refit(1)
    after = top_unsampled_variance(m)
    assert after.mean() > 5 * before.mean()
    assert np.median(after) > before.max()
    v_top = m.velocity(1, c, a)
    assert np.abs(v_top).max() < 0.1  # the top sample (0), not an average with rung 0 (1)
    assert m.velocity(0, c, a) == pytest.approx(ACTIONS[a], abs=0.05)


def test_a_surprising_sample_refits_its_rung():
    m = ladder_model(surprise=4.0)
    agreeing_top_samples(m)
    n_fit = m.summary()["rungs"][1]["n_last_fit"]
    c, a = DOOR
    m.add(1, c, a, c, dt=1.0, speed=1.0)
    s = m.summary()["rungs"][1]
    assert s["n"] == n_fit + 1 == s["n_last_fit"]
    assert np.abs(m.velocity(1, c, a)).max() < 0.1


# --- the planner's view ------------------------------------------------------------------------
def direct(m: ARVelocityModels, i: int, grid: OccupancyGrid, speed: float):
    S, A = grid.n_cells, 4
    X = features(np.repeat(grid.centres(), A, axis=0), np.tile(np.arange(A), S))
    mean, var = m.model.predict(i, X)
    vel = (mean + m.prior(np.tile(np.arange(A), S))) * speed
    return vel.reshape(S, A, 2), var.reshape(S, A)


def test_views_equal_direct_predictions_at_the_cell_centres():
    """Three rungs on different grids, samples interleaved (incremental updates, retargeting,
    refits): every view equals the model's own prediction at its grid's cell centres."""
    grids = [
        OccupancyGrid.empty((-4, -4, 4, 4), 2.0),
        GRID,
        OccupancyGrid.empty((-3.5, -3.5, 3.5, 3.5), 0.5),
    ]
    speeds = [1.0, 0.5, 2.0]
    m = ARVelocityModels(GPConfig(max_fit_points=50), 3, rho_bounds=(0.0, 1.5))
    views = [
        ARRungModel(m, i, g, dt=1.0, speed=s)
        for i, (g, s) in enumerate(zip(grids, speeds, strict=True))
    ]
    rng = np.random.default_rng(5)
    for step in range(70):
        i = int(rng.choice(3, p=[0.5, 0.3, 0.2]))
        c = rng.uniform(-3, 3, 2)
        a = int(rng.integers(4))
        blocked = i == 2 and c[0] > 0
        nxt = c if blocked else c + ACTIONS[a] * speeds[i] + rng.normal(0, 0.02, 2)
        m.add(i, c, a, nxt, dt=1.0, speed=speeds[i])
        if step % 7 == 0 or step > 60:
            j = int(rng.integers(3))
            views[j].sync()
            vel, var = direct(m, j, grids[j], speeds[j])
            np.testing.assert_allclose(views[j].velocity(), vel, atol=1e-8)
            np.testing.assert_allclose(views[j].variance(), var, atol=1e-8)
    assert all(m.n(i) > 0 for i in range(3))
    assert all(m.summary()["rungs"][i]["n_last_fit"] >= 8 for i in range(3))
    tab = views[2].tabular(Rewards(), goal_cell=0)
    np.testing.assert_allclose(tab.prob.sum(axis=-1), 1.0)


def test_a_surprise_refit_starts_from_the_current_parameters_only(monkeypatch):
    """With ``surprise_restarts`` 0, scheduled refits search with random restarts, a surprising
    sample only corrects the current fit locally (a refit from the current parameters alone)."""
    m = ladder_model(surprise=4.0, surprise_restarts=0)
    agreeing_top_samples(m)
    starts = []
    original = AutoregressiveGP._random_start

    def counted(self, *args):
        starts.append(1)
        return original(self, *args)

    monkeypatch.setattr(AutoregressiveGP, "_random_start", counted)
    c, a = DOOR
    m.add(1, c, a, c, dt=1.0, speed=1.0)
    assert m.summary()["rungs"][1]["n_last_fit"] == m.n(1)  # refitted on the surprise
    assert starts == []
    m.refit(1)  # asked (as the doubling schedule does): with the restarts
    assert len(starts) == m.model.restarts == 1


def test_surprise_refits_wait_until_the_rung_has_grown():
    """With ``surprise_growth`` 0.5, a rung last fitted at n = 10 refits on a surprise only once
    it holds more than 15 samples: a burst of surprises is one refit, not one per sample."""
    m = ladder_model(surprise=4.0, surprise_growth=0.5)
    agreeing_top_samples(m)
    assert m.summary()["rungs"][1]["n_last_fit"] == m.n(1) == 10
    c, a = DOOR
    m.add(1, c, a, c, dt=1.0, speed=1.0)  # surprising, but only one sample more: no refit
    assert m.summary()["rungs"][1]["n_last_fit"] == 10
    rng = np.random.default_rng(2)
    for c, a in TOP[:4]:
        c = np.array(c)
        m.add(1, c, a, c + ACTIONS[a] + rng.normal(0, 0.01, 2), dt=1.0, speed=1.0)
    assert m.n(1) == 15 and m.summary()["rungs"][1]["n_last_fit"] == 10
    far = np.array([-3.0, 3.0])  # free in rung 0; this one is blocked too
    m.add(1, far, 1, far, dt=1.0, speed=1.0)
    assert m.summary()["rungs"][1]["n_last_fit"] == 16
