"""AL-DMPs and time DMPs from Python against an independent integrator written here in
numpy (classical RK4 on the paper's equations, fine steps), and Φ against integration."""

import numpy as np
import pytest

import im2path


def forcing(cfg, w, x):
    """f(x) = sum_k w_k psi_k(x) x / sum_k psi_k(x), psi_k = exp(-h_k (x - c_k)^2); w (N, d)."""
    psi = np.exp(-cfg.widths * (x - cfg.centers) ** 2)
    return (psi @ w) * x / psi.sum()


def rk4(deriv, state, t0, t1, steps):
    """States at t0 + i (t1 - t0) / steps, i = 0..steps."""
    h = (t1 - t0) / steps
    out = [state]
    for i in range(steps):
        t = t0 + i * h
        k1 = deriv(t, state)
        k2 = deriv(t + h / 2, state + h / 2 * k1)
        k3 = deriv(t + h / 2, state + h / 2 * k2)
        k4 = deriv(t + h, state + h * k3)
        state = state + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        out.append(state)
    return np.array(out)


def aldmp_reference(p, s_values, steps=4000):
    """y(s) of y'' = az (bz (g - y) - y') + f(x(s)), x = exp(-ax s), from (y0, y0')."""
    cfg, w, g = p.config, p.weights, p.goal

    def deriv(s, state):
        y, z = state
        x = np.exp(-cfg.alpha_x * s)
        return np.array([z, cfg.alpha_z * (cfg.beta_z * (g - y) - z) + forcing(cfg, w, x)])

    states = rk4(deriv, np.array([p.start, p.start_velocity]), 0.0, 1.0, steps)
    grid = np.linspace(0.0, 1.0, steps + 1)
    return np.stack([np.interp(s_values, grid, states[:, 0, l]) for l in range(p.dim)], axis=1)


def quarter_circle(n=300, r=10.0):
    a = np.linspace(0.0, np.pi / 2, n)
    return np.c_[r * np.cos(a), r * np.sin(a)]


def random_aldmp(rng, cfg=None):
    cfg = cfg or im2path.Config()
    n = cfg.n_basis
    v = np.concatenate([rng.uniform(0, 40, 2), rng.uniform(-100, 100, 2), rng.uniform(0, 40, 2), rng.uniform(-3000, 3000, 2 * n)])
    return im2path.AlDmp.from_vec(v, dim=2, config=cfg)


def test_integrate_matches_an_independent_rk4():
    rng = np.random.default_rng(5)
    s = np.linspace(0.0, 1.0, 41)
    for cfg in [im2path.Config(), im2path.Config(n_basis=10, alpha_z=30.0, alpha_x=3.0)]:
        p = random_aldmp(rng, cfg)
        y, dy, ddy = p.integrate(s)
        ref = aldmp_reference(p, s)
        assert y.shape == (41, 2) and dy.shape == (41, 2) and ddy.shape == (41, 2)
        # Linear interpolation of the fine reference costs about (h^2/8)|y''| ~ 1e-4 px.
        assert np.abs(y - ref).max() < 1e-3 * max(1.0, np.abs(ref).max() / 100)
        np.testing.assert_allclose(y[0], p.start, atol=1e-12)
        np.testing.assert_allclose(dy[0], p.start_velocity, atol=1e-9)


def test_fits_reproduce_a_quarter_circle_and_its_length():
    points = quarter_circle()
    for optimal, bound in [(False, 0.05), (True, 0.01)]:
        p = im2path.AlDmp.fit(points, optimal=optimal)
        s = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))]
        y, _, _ = p.integrate(s / s[-1])
        assert np.abs(y - points).max() < bound, optimal
    p = im2path.AlDmp.fit(points)
    polyline = np.linalg.norm(np.diff(points, axis=0), axis=1).sum()
    assert p.length == pytest.approx(polyline, rel=1e-9), "eq 15: ||y0'|| is the path length"
    np.testing.assert_array_equal(p.start, points[0])
    np.testing.assert_array_equal(p.goal, points[-1])


def test_flat_vectors_round_trip_in_the_documented_layout():
    rng = np.random.default_rng(1)
    p = random_aldmp(rng)
    v = p.to_vec()
    assert v.shape == (56,)
    np.testing.assert_array_equal(v[0:2], p.start)
    np.testing.assert_array_equal(v[2:4], p.start_velocity)
    np.testing.assert_array_equal(v[4:6], p.goal)
    np.testing.assert_array_equal(v[6:].reshape(2, 25).T, p.weights)  # column-major w
    np.testing.assert_array_equal(im2path.AlDmp.from_vec(v).to_vec(), v)


def test_phi_times_parameters_is_the_integrated_path():
    rng = np.random.default_rng(2)
    grid = np.linspace(0.0, 1.0, 60)
    phi = im2path.sensitivity_matrix(grid)
    assert phi.shape == (120, 56)
    for _ in range(3):
        p = random_aldmp(rng)
        y, _, _ = p.integrate(grid)
        np.testing.assert_allclose(phi @ p.to_vec(), y.reshape(-1), atol=1e-8 * np.abs(y).max())


def test_a_similar_primitive_traces_the_mapped_path():
    p = random_aldmp(np.random.default_rng(3))
    s = np.linspace(0.0, 1.0, 30)
    y, _, _ = p.integrate(s)
    q, _, _ = p.similar(2.5, [10.0, -3.0]).integrate(s)
    np.testing.assert_allclose(q, [10.0, -3.0] + 2.5 * y, atol=1e-9 * np.abs(q).max())


def time_dmp_reference(p, times, steps=6000):
    """tau^2 y'' = az (bz (g - y) - tau y') + f(x(t)), x = exp(-ax t / tau), from rest."""
    cfg, w, g, tau = p.config, p.weights, p.goal, p.config.tau

    def deriv(t, state):
        y, v = state
        x = np.exp(-cfg.alpha_x * t / tau)
        return np.array([v, (cfg.alpha_z * (cfg.beta_z * (g - y) - tau * v) + forcing(cfg, w, x)) / tau**2])

    states = rk4(deriv, np.array([p.start, np.zeros(p.dim)]), 0.0, tau, steps)
    grid = np.linspace(0.0, tau, steps + 1)
    return np.stack([np.interp(times, grid, states[:, 0, l]) for l in range(p.dim)], axis=1)


def test_time_dmp_fits_and_integrates_like_the_reference():
    cfg = im2path.Config()
    t = cfg.time_grid()
    assert t.shape == (301,) and t[-1] == 3.0
    r = t / cfg.tau
    jerk = 10 * r**3 - 15 * r**4 + 6 * r**5
    trajectory = np.c_[5 + 27 * jerk + 3 * np.sin(np.pi * jerk), 30 - 22 * jerk]  # at rest at both ends
    for optimal, bound in [(False, 0.05), (True, 0.01)]:
        p = im2path.TimeDmp.fit(trajectory, optimal=optimal)
        y, dy, _ = p.integrate(t)
        assert np.abs(y - trajectory).max() < bound, optimal
        np.testing.assert_allclose(dy[0], 0.0, atol=1e-9)
    ref = time_dmp_reference(p, t)
    assert np.abs(y - ref).max() < 1e-3
    phi = im2path.sensitivity_matrix(t, kind="time")
    np.testing.assert_allclose(phi @ p.to_vec(), y.reshape(-1), atol=1e-8 * np.abs(y).max())


def test_config_defaults_and_placement():
    cfg = im2path.Config()
    assert (cfg.n_basis, cfg.alpha_z, cfg.beta_z, cfg.alpha_x, cfg.tau, cfg.dt) == (25, 48.0, 12.0, 2.0, 3.0, 0.01)
    np.testing.assert_allclose(cfg.centers, np.exp(-2.0 * np.linspace(0, 1, 25)))
    sigma2 = (np.diff(cfg.centers) / 2) ** 2
    np.testing.assert_allclose(cfg.widths, 1 / (2 * np.r_[sigma2, sigma2[-1]]))
    other = im2path.Config(n_basis=8, alpha_x=4.0)
    np.testing.assert_allclose(other.centers, np.exp(-4.0 * np.linspace(0, 1, 8)))
    assert other.beta_z == 12.0 and im2path.Config(alpha_z=20.0).beta_z == 5.0
