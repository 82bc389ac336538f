"""The simulated loop's delay margin (semi-implicit Euler, whole-sample delay) against the compiled step
loop itself, a brute-force spectral-radius scan and the continuous margin it converges to as dt -> 0."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from dipbalance.core.lqr import design
from dipbalance.core.model import body_from_config
from dipbalance.core.simulate import step_loop
from dipbalance.core.stability import delay_margin, discrete_delay_margin, discrete_loop, discrete_radius


@pytest.fixture(scope="module")
def loop():

    cfg = yaml.safe_load((Path(__file__).parents[1] / "config" / "config.yaml").read_text())
    body = body_from_config("table1", cfg["body_models"]["table1"])
    return body, design(body, 1e6, 0.3).K


def test_discrete_loop_is_the_compiled_step_loop_linearised(loop):
    """A tiny impulse through the compiled loop (nonlinear, delay 7 samples) follows x_{k+1} = Phi x_k + Gamma u_k."""
    body, K = loop
    dt, d, n = 1e-3, 7, 400
    w = np.zeros((n, 2))
    w[0] = [1e-6, -2e-6]
    x, _, tau, fail = step_loop(body.kernel_constants(), K, w, dt, 1.0, d)
    assert fail == -1
    Phi, Gamma = discrete_loop(body, dt)
    y = np.zeros((n, 4))
    for k in range(n - 1):
        u = -K @ y[k - d] if k >= d else np.zeros(2)
        y[k + 1] = Phi @ y[k] + Gamma @ (u + w[k])
    scale = np.abs(y).max()
    np.testing.assert_allclose(x, y, rtol=0, atol=1e-6 * scale)  # nonlinear terms ~ (1e-6)^2


def test_whole_sample_margin_matches_a_brute_force_scan(loop):
    body, K = loop
    fs = 200.0
    m = discrete_delay_margin(body, K, fs)
    Phi, Gamma = discrete_loop(body, 1 / fs)
    radius = [discrete_radius(Phi, Gamma, K, d) for d in range(m.stable + 4)]
    assert all(r < 1 for r in radius[: m.stable + 1]) and radius[m.stable + 1] >= 1
    assert m.stable < m.samples <= m.stable + 1


def test_discrete_margin_converges_to_the_continuous_one(loop):
    """The semi-implicit Euler loop's margin differs from the continuous margin by O(dt)."""
    body, K = loop
    tau = delay_margin(body, K).delay
    err = {fs: discrete_delay_margin(body, K, fs).delay - tau for fs in (250.0, 1000.0)}
    assert abs(err[1000.0]) < 1e-3  # 74.17 ms against 74.70 ms at 1 kHz
    assert abs(err[1000.0]) < abs(err[250.0]) / 2
