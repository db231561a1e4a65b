"""The module's functions against independent computations written here: closed forms, special
cases, batch against recursive, cross-checks between parts (fixed seeds)."""
import numpy as np
import pytest

import armpc


def first_order(a, b):
    """y(k) = a y(k-1) + b u(k-1) as an exact ARMarkov model (mu = 1, n = 1)."""
    tm = armpc.TransferMatrix([[armpc.DiscreteTransferFunction([0.0, b], [1.0, -a])]])
    return armpc.model_from_transfer_function(tm, mu=1, n=1)


def test_transfer_function_conversion_keeps_the_impulse_response():
    tf = armpc.c2d([1.0], [15.0, 23.0, 9.0, 1.0], 1.0)
    tm = armpc.TransferMatrix([[tf]])
    model = armpc.model_from_transfer_function(tm, mu=10)
    assert (model.mu, model.n) == (10, tm.minimum_residual_order())
    h_model = np.array([h[0, 0] for h in model.impulse_response(40)])
    h_tf = np.array(tf.impulse_response(40))
    np.testing.assert_allclose(h_model, h_tf, rtol=0, atol=1e-12)
    # The ZOH step response of 1/((s+1)(3s+1)(5s+1)) settles at the DC gain 1.
    assert model.steady_state_gain()[0, 0] == pytest.approx(1.0, abs=1e-9)


def test_first_move_is_the_closed_form():
    a, b, n2, lam, r = 0.8, 0.5, 5, 0.3, 2.0
    s = np.array([b * (1 - a**i) / (1 - a) for i in range(1, n2 + 1)])
    expected = r * s.sum() / (s @ s + lam)
    tuning = armpc.ControllerTuning("c", prediction_horizon=n2, control_horizon=1, move_weight=np.array([lam]))
    loop = armpc.LoopController(first_order(a, b), [tuning])
    loop.reset(np.zeros(1), np.zeros(1))
    move = loop.step(np.zeros(1), np.zeros(1), np.array([r]))
    assert move["du"][0] == pytest.approx(expected, rel=1e-12)
    design = armpc.ControllerDesign(first_order(a, b), tuning)
    np.testing.assert_allclose(design.dynamic[:, 0], s, rtol=1e-13)
    du = design.unconstrained_moves(np.full(n2, r), np.zeros(1))
    assert du[0] == pytest.approx(expected, rel=1e-12)


def test_rate_limited_move_is_the_limit_and_blend_is_linear():
    model = first_order(0.8, 0.5)
    c0 = armpc.ControllerTuning("slow", 5, 1, move_weight=np.array([1.0]))
    c1 = armpc.ControllerTuning("fast", 5, 1, move_weight=np.array([0.01]))
    free = armpc.LoopController(model, [c0, c1])
    limited = armpc.LoopController(model, [c0, c1], du_min=np.array([-0.2]), du_max=np.array([0.2]))
    for loop in (free, limited):
        loop.reset(np.zeros(1), np.zeros(1))
    m = free.step(np.zeros(1), np.zeros(1), np.array([1.0]), alpha=0.25)
    d0, d1 = m["controller_moves"][0][0], m["controller_moves"][1][0]
    assert m["du"][0] == pytest.approx(0.75 * d0 + 0.25 * d1, rel=1e-12)
    assert min(d0, d1) > 0.2
    assert limited.step(np.zeros(1), np.zeros(1), np.array([1.0]), alpha=0.25)["du"][0] == pytest.approx(0.2, abs=1e-12)


def test_move_solver_box_qp_is_the_clipped_minimiser():
    # Diagonal P, M = 2, nu = 1: 1/2 p_i du_i^2 + q_i du_i under |du_i| <= 0.3 and
    # |u_prev + du_0 + du_1| <= 10 (inactive): du_i = clip(-q_i / p_i).
    p, q = np.array([2.0, 4.0]), np.array([-1.0, 0.4])
    solver = armpc.MoveSolver(np.diag(p), nu=1, control_horizon=2, du_min=np.array([-0.3]), du_max=np.array([0.3]),
                              u_min=np.array([-10.0]), u_max=np.array([10.0]))
    s = solver.solve(q, np.zeros(1))
    np.testing.assert_allclose(s["dU"], np.clip(-q / p, -0.3, 0.3), atol=1e-9)
    assert s["status"] == "solved"
    du = s["dU"]
    assert s["objective"] == pytest.approx(0.5 * du @ np.diag(p) @ du + q @ du, rel=1e-9)


def prbs_record(seed, samples, a=(1.5, -0.7), b=(0.0, 1.0, 0.5), noise=0.0):
    rng = np.random.default_rng(seed)
    u = np.where(rng.random(samples) < 0.5, -1.0, 1.0)
    y = np.zeros(samples)
    for k in range(samples):
        y[k] = sum(a[j] * y[k - 1 - j] for j in range(len(a)) if k - 1 - j >= 0)
        y[k] += sum(b[j] * u[k - j] for j in range(len(b)) if k - j >= 0)
    y += noise * rng.standard_normal(samples)
    return y[None, :], u[None, :]


def test_least_squares_recovers_an_exact_arx_plant_and_rls_agrees():
    y, u = prbs_record(7, 400)
    fit = armpc.least_squares(y, u, mu=1, n=2)
    np.testing.assert_allclose([fit.model.ar[0][0, 0], fit.model.ar[1][0, 0]], [-1.5, 0.7], atol=1e-10)
    np.testing.assert_allclose([fit.model.input[0][0, 0], fit.model.input[1][0, 0]], [1.0, 0.5], atol=1e-10)
    assert fit.loss < 1e-18
    # Recursive LS (lambda = 1) started from a batch on the first part equals the batch on all.
    noisy_y, noisy_u = prbs_record(8, 600, noise=0.05)
    phi, targets, _ = armpc.regression(noisy_y, noisy_u, mu=1, n=2)
    head = 100
    start = armpc.least_squares(noisy_y[:, : head + 2], noisy_u[:, : head + 2], mu=1, n=2)
    rls = armpc.RecursiveLeastSquares.from_batch(start)
    for row in range(start.samples, phi.shape[0]):
        assert rls.update(targets[row], phi[row])
    batch = armpc.least_squares(noisy_y, noisy_u, mu=1, n=2)
    np.testing.assert_allclose(rls.weights, batch.weights, atol=1e-8)
    np.testing.assert_allclose(rls.model(nu=1, mu=1, n=2).ar[0], batch.model.ar[0], atol=1e-8)


def test_audi_losses_agree_with_least_squares_of_each_order():
    y, u = prbs_record(9, 500, noise=0.02)
    audi = armpc.audi(y, u, mu=3, max_order=3)
    assert audi.suggested_order == 2
    for row in audi.losses:
        m = audi.model(row["order"])
        assert (m.mu, m.n) == (3, row["order"])
    # Order 2 from AUDI's one factor and from a direct LS over the same samples (AUDI fits every
    # order from the largest order's first sample, mu + n_max - 1 = 5; LS of order 2 starts at
    # mu + 2 - 1 = 4, so it gets the record from sample 1 on).
    direct = armpc.least_squares(y[:, 1:], u[:, 1:], mu=3, n=2)
    assert direct.samples == audi.samples
    np.testing.assert_allclose(audi.weights(2), direct.weights, atol=1e-9)
    assert audi.losses[2]["loss"] == pytest.approx(direct.loss, rel=1e-9)
    assert audi.losses[2]["loss"] < audi.losses[1]["loss"] < audi.losses[0]["loss"]


def test_era_realizes_the_markov_blocks():
    model = armpc.model_from_transfer_function(
        armpc.TransferMatrix([[armpc.DiscreteTransferFunction([0.0, 1.0, 0.5], [1.0, -1.5, 0.7])]]), mu=30, n=2)
    blocks = model.impulse_response(30)
    r = armpc.era(blocks, order=2)
    assert r.order == 2
    for h, g in zip(r.markov_blocks(30), blocks):
        np.testing.assert_allclose(h, g, atol=1e-10)
    np.testing.assert_allclose(sorted(abs(np.linalg.eigvals(r.A))), sorted(abs(np.roots([1.0, -1.5, 0.7]))), atol=1e-9)


def test_disturbance_model_finds_the_c_polynomial():
    rng = np.random.default_rng(11)
    n = 4000
    u = np.where(rng.random(n) < 0.5, -1.0, 1.0)
    e = 0.1 * rng.standard_normal(n)
    y = np.zeros(n)
    for k in range(1, n):
        # y(k) = 0.8 y(k-1) + u(k-1) + e(k) + 0.6 e(k-1)
        y[k] = 0.8 * y[k - 1] + u[k - 1] + e[k] + 0.6 * e[k - 1]
    r = armpc.disturbance_model(y[None, :], u[None, :], mu=1, n=1, c_order=1)
    assert r["c_polynomials"][0][1] == pytest.approx(0.6, abs=0.05)
    assert r["model"].ar[0][0, 0] == pytest.approx(-0.8, abs=0.02)


def test_certificate_levels():
    contraction0 = np.diag([0.5, -0.3])
    contraction1 = np.array([[0.2, 0.4], [0.0, 0.6]])
    c = armpc.certify_alpha_pair(contraction0, contraction1)
    assert c.level == "switching" and c.certified()
    assert c.stability.rho < 1 and c.stability.margin == pytest.approx(1 - c.stability.rho)
    # A common quadratic Lyapunov function: A_i' P A_i < rho^2 P for both vertices.
    p = c.stability.lyapunov_matrix
    if p.size:
        for a in (contraction0, contraction1):
            assert np.linalg.eigvalsh(c.stability.rho**2 * p - a.T @ p @ a).min() > -1e-9
    # Both vertices stable, their mid blend not: [[0, 2], [0, 0]] and [[0, 0], [2, 0]]'s average
    # has eigenvalues +-1.
    a0, a1 = np.array([[0.0, 2.5], [0.0, 0.0]]), np.array([[0.0, 0.0], [2.5, 0.0]])
    assert armpc.certify_alpha_pair(a0, a1).level == "none"
    assert armpc.spectral_radius(0.5 * (a0 + a1)) == pytest.approx(1.25)


def test_rho_rb_of_a_scalar_loop():
    # sigma_min(a - e^jw) for a scalar a in (0, 1) is smallest at w = 0: 1 - a.
    rho, w = armpc.rho_rb(np.array([[0.6]]))
    assert rho == pytest.approx(0.4, abs=1e-9) and w == pytest.approx(0.0, abs=1e-6)
    assert armpc.unstructured_margin(np.array([[0.6]]), np.pi) == pytest.approx(1.6)


def test_core_errors_are_python_exceptions_with_the_message():
    with pytest.raises(armpc.DesignError, match="ArmarkovModel"):
        armpc.ArmarkovModel([np.full((1, 1), np.nan)])
    with pytest.raises(ValueError):
        armpc.ControllerDesign(first_order(0.8, 0.5), armpc.ControllerTuning("c", prediction_horizon=0))
    with pytest.raises(armpc.DesignError, match="input u1"):
        armpc.check_data(np.zeros((1, 5)), np.array([[0.0, 1.0, np.nan, 0.0, 1.0]]))
    with pytest.raises(armpc.ConfigError, match="cannot|open|no such"):
        armpc.load_model("/nonexistent/model.yaml")
    loop = armpc.LoopController(first_order(0.8, 0.5), [armpc.ControllerTuning("c", 5, 1)])
    with pytest.raises(armpc.DesignError, match="step: y needs 1 values, got 2"):
        loop.step(np.zeros(2), np.zeros(1), np.zeros(1))
    with pytest.raises(armpc.DesignError, match="reset: u_applied needs 1 values, got 3"):
        loop.reset(np.zeros(1), np.zeros(3))
    solver = armpc.MoveSolver(np.eye(2), 1, 2, -np.ones(1), np.ones(1), -np.ones(1), np.ones(1))
    with pytest.raises(armpc.DesignError, match="q"):
        solver.solve(np.zeros(3), np.zeros(1))


def test_example_script_writes_its_plot(examples, tmp_path):
    import pathlib
    import subprocess
    import sys

    script = pathlib.Path(__file__).parents[1] / "examples" / "identify_design_certify.py"
    png = tmp_path / "lqg.png"
    p = subprocess.run([sys.executable, str(script), str(examples / "thesis-11-31-prbs.csv"), str(png)],
                       capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    assert "certificate of the blend M1 -> M2:" in p.stdout
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10000
