"""SHL network: Jacobians and update law against finite differences, Lyapunov helper."""

import numpy as np
import pytest

from aff_common import compiled
from aff_common.nn import _sigmoid_output, lyapunov_p, ShlNetwork, with_bias


def _random_net(rng, n_in=6, n_h=8, n_out=3):
    net = ShlNetwork(n_in, np.linspace(0.2, 1.6, n_h), n_out, gamma_w=0.7, gamma_v=1.3,
                     w0=rng.normal(size=(n_h + 1, n_out)), v0=rng.normal(size=(n_in, n_h)))
    mu = with_bias(rng.normal(size=n_in - 1))
    return net, mu


def test_with_bias_prepends_one():
    np.testing.assert_array_equal(with_bias([2.0, 3.0]), [1.0, 2.0, 3.0])


def test_zero_weights_give_zero_output():
    net = ShlNetwork(6, np.linspace(0.2, 1.6, 8))
    assert net.output(with_bias(np.ones(5))) == pytest.approx([0.0])


def test_output_matches_definition():
    rng = np.random.default_rng(1)
    net, mu = _random_net(rng)
    z = net.V.T @ mu
    sb = np.concatenate(([1.0], 1.0 / (1.0 + np.exp(-net.a * z))))
    np.testing.assert_allclose(net.output(mu), net.W.T @ sb, rtol=1e-14)


def test_sigma_prime_matches_finite_differences():
    rng = np.random.default_rng(2)
    net, mu = _random_net(rng)
    z = net.V.T @ mu
    eps = 1e-6
    fd = np.column_stack([(net.sigma_bar(z + eps * np.eye(net.n_h)[i])
                           - net.sigma_bar(z - eps * np.eye(net.n_h)[i])) / (2 * eps)
                          for i in range(net.n_h)])
    sp = net.sigma_prime(z)
    assert sp.shape == (net.n_h + 1, net.n_h)
    np.testing.assert_array_equal(sp[0], 0.0)
    np.testing.assert_allclose(sp, fd, atol=1e-9)


def test_v_update_is_the_gradient_of_r_dot_y():
    """The V term ``mu r^T W^T sigma'`` is d(r . y)/dV; the W term is sigma_bar r^T - ..."""
    rng = np.random.default_rng(3)
    net, mu = _random_net(rng)
    r = rng.normal(size=net.n_out)
    eps = 1e-6
    grad_v = np.zeros_like(net.V)
    v0 = net.V.copy()
    for i in range(net.n_in):
        for j in range(net.n_h):
            net.V = v0.copy()
            net.V[i, j] += eps
            up = r @ net.output(mu)
            net.V[i, j] -= 2 * eps
            grad_v[i, j] = (up - r @ net.output(mu)) / (2 * eps)
    net.V = v0
    z = net.V.T @ mu
    np.testing.assert_allclose(np.outer(mu, r @ net.W.T @ net.sigma_prime(z)), grad_v,
                               atol=1e-8)


def test_update_law_one_euler_step():
    rng = np.random.default_rng(4)
    net, mu = _random_net(rng)
    r = rng.normal(size=net.n_out)
    w0, v0 = net.W.copy(), net.V.copy()
    dt, kw, kv = 0.02, 0.2, 0.1
    z = v0.T @ mu
    sb, sp = net.sigma_bar(z), net.sigma_prime(z)
    w_exp = w0 - dt * 0.7 * (np.outer(sb - sp @ z, r) + kw * w0)
    v_exp = v0 - dt * 1.3 * (np.outer(mu, r @ w0.T @ sp) + kv * v0)
    net.update(mu, r, dt, kw, kv)
    np.testing.assert_allclose(net.W, w_exp, rtol=1e-13)
    np.testing.assert_allclose(net.V, v_exp, rtol=1e-13)


def test_sigma_modification_alone_decays_weights_exponentially():
    rng = np.random.default_rng(5)
    net, mu = _random_net(rng)
    w0 = net.W.copy()
    for _ in range(100):
        net.update(mu, np.zeros(net.n_out), 0.01, damping_w=0.2)
    np.testing.assert_allclose(net.W, w0 * (1 - 0.01 * 0.7 * 0.2) ** 100, rtol=1e-12)


def test_weight_norm_bound():
    rng = np.random.default_rng(6)
    net = ShlNetwork(6, np.linspace(0.2, 1.6, 8), 1, 10.0, 10.0, w_norm_max=2.0, v_norm_max=1.0)
    mu = with_bias(rng.normal(size=5))
    for _ in range(200):
        net.update(mu, [5.0], 0.02)
    assert net.w_norm == pytest.approx(2.0)
    assert net.v_norm == pytest.approx(1.0)


def test_lyapunov_scalar_is_q_over_two_alpha():
    assert lyapunov_p(-0.25, 0.5)[0, 0] == pytest.approx(1.0, rel=1e-14)
    assert lyapunov_p(-0.25, 1.0)[0, 0] == pytest.approx(2.0, rel=1e-14)


def test_lyapunov_matrix_solves_equation():
    a = np.array([[0.0, 1.0], [-0.25, -0.8]])
    p = lyapunov_p(a, np.eye(2))
    np.testing.assert_allclose(a.T @ p + p @ a, -np.eye(2), atol=1e-12)
    assert np.all(np.linalg.eigvalsh(p) > 0)


def test_one_output_compiled_forms_are_the_numpy_form_to_rounding():
    """
    Forward pass and update of a one-output network, compiled and numpy.

    The sigmoids and the weight updates are elementwise IEEE operations in the same order in
    both forms (``V^T mu`` is numpy's in both), so they agree bit for bit; ``V`` by value, as
    its ``r^T W^T`` is a one-term product in BLAS (one rounding in any kernel). The output
    ``W^T sigma_bar`` is a BLAS dot product in the numpy form, whose order of operations depends
    on the CPU's OpenBLAS kernel: there the compiled output is its own exact FMA chain
    (``py_func``, bit for bit) and numpy's within ``dot_rounding_bound``.
    """
    if compiled.numba is None:
        pytest.skip('numba not installed: every network runs the numpy form')
    rng = np.random.default_rng(7)
    fast, _ = _random_net(rng, n_out=1)
    assert fast._compiled
    slow = ShlNetwork(6, fast.a, 1, gamma_w=0.7, gamma_v=1.3, w0=fast.W, v0=fast.V)
    slow._compiled = False
    zero_signs = 0
    for k in range(600):
        mu = with_bias(rng.normal(size=5) * rng.uniform(0.1, 5.0))
        # r = 0 on some steps (a zero error, the dead-zone): signed zero products.
        r = 0.0 if k % 7 == 0 else float(rng.normal() * 10.0 ** rng.uniform(-3, 2))
        dt, k_w, k_v = 0.02, float(rng.uniform(0, 0.1)), float(rng.uniform(0, 0.1))
        w_before = fast.W.copy()
        (y_fast, trace), (y_slow, trace_slow) = fast.forward(mu), slow.forward(mu)
        exact_y, exact_s = np.empty(1), np.empty(fast.n_h)
        _sigmoid_output.py_func(fast.a, trace[1], w_before, exact_y, exact_s)
        assert y_fast.tobytes() == exact_y.tobytes()
        sigma_bar = np.concatenate(([1.0], trace[2]))
        assert abs(y_fast[0] - y_slow[0]) <= compiled.dot_rounding_bound(w_before[:, 0],
                                                                         sigma_bar)
        assert trace[2].tobytes() == trace_slow[2].tobytes() == exact_s.tobytes()
        fast.update(mu, r, dt, k_w, k_v, trace)
        slow.update(mu, r, dt, k_w, k_v, trace_slow)
        assert fast.W.tobytes() == slow.W.tobytes()
        np.testing.assert_array_equal(fast.V, slow.V)
        zero_signs += r == 0.0 and bool(np.signbit(fast.W).any())
    assert zero_signs > 10
    # The numpy form still runs where it must: several outputs (the autopilot's network).
    assert not _random_net(rng, n_out=3)[0]._compiled
