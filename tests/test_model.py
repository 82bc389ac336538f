"""Tests of dipbalance.core.model against Table 1, hand derivations, an independent
Lagrangian, finite differences and energy conservation."""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import AUTHORS_M0, TABLE1, ref_com, ref_kinetic, ref_lagrangian_ddq, ref_potential

from dipbalance.core.model import (
    BodyParams,
    SingleParams,
    body_from_config,
    com_acceleration,
    com_jacobian,
    com_jacobian_dot,
    com_position,
    coriolis_matrix,
    forward_dynamics,
    gravity_vector,
    linearize,
    mass_matrix,
    output_matrices,
    single_from_body,
)

P = TABLE1


def _bodies():
    return [BodyParams(), body_from_config("authors_code", {"mass_matrix_upright": AUTHORS_M0})]


def _random_states(rng, n):
    q = rng.uniform(-0.6, 0.6, size=(n, 2))
    dq = rng.uniform(-2.0, 2.0, size=(n, 2))
    tau = rng.uniform(-150.0, 150.0, size=(n, 2))
    return np.hstack([q, dq]), tau


# ----------------------------------------------------------------------------- Table 1


def test_table1_defaults():
    p = BodyParams()
    for k, v in TABLE1.items():
        assert getattr(p, k) == v, k
    assert p.inertia_override is None
    assert p.m == pytest.approx(26.30 + 42.88, abs=1e-12)
    assert p.mass_fractions == pytest.approx((26.30 / 69.18, 42.88 / 69.18), abs=1e-15)


def test_com_height_upright():
    expected = (P["m1"] * P["c1"] + P["m2"] * (P["l1"] + P["c2"])) / (P["m1"] + P["m2"])
    p = BodyParams()
    assert p.com_height_upright == pytest.approx(expected, rel=1e-13)
    assert p.com_height_upright == pytest.approx(0.967, abs=5e-4)
    # and it is where com_position puts the CoM at q = 0
    rx, rz = com_position(p, 0.0, 0.0)
    assert rx == pytest.approx(0.0, abs=1e-15)
    assert rz == pytest.approx(expected, rel=1e-13)


# ----------------------------------------------------------------------------- mass matrix


def _hand_mass_matrix(q2):
    # Appendix 2 with j' = j + m c^2 (parallel-axis theorem)
    j1p = P["j1"] + P["m1"] * P["c1"] ** 2
    j2p = P["j2"] + P["m2"] * P["c2"] ** 2
    h = P["m2"] * P["l1"] * P["c2"] * np.cos(q2)
    return np.array([[j1p + j2p + P["m2"] * (P["l1"] ** 2) + 2 * h, j2p + h], [j2p + h, j2p]])


def test_mass_matrix_upright_hand_values():
    M = mass_matrix(BodyParams(), (0.0, 0.0))
    np.testing.assert_allclose(M, [[74.395, 19.296], [19.296, 6.953]], atol=6e-4)
    np.testing.assert_allclose(M, _hand_mass_matrix(0.0), rtol=1e-13)


@pytest.mark.parametrize("q", [(0.3, -0.7), (-1.0, 1.2), (0.0, np.pi / 2), (2.0, 3.0)])
def test_mass_matrix_appendix2_any_posture(q):
    M = mass_matrix(BodyParams(), q)
    np.testing.assert_allclose(M, _hand_mass_matrix(q[1]), rtol=1e-13)
    np.testing.assert_allclose(M, M.T, rtol=0, atol=0)
    assert np.all(np.linalg.eigvalsh(M) > 0)


def test_authors_code_mass_matrix():
    p = body_from_config("authors_code", {"mass_matrix_upright": AUTHORS_M0})
    assert p.name == "authors_code"
    np.testing.assert_allclose(mass_matrix(p, (0.0, 0.0)), AUTHORS_M0, rtol=1e-14, atol=1e-14)
    # the constants implied by M(0) (hand-solved from M11 = t1 + 2 t2, M12 = t3 + t2, M22 = t3)
    t3 = 6.982
    t2 = 19.197 - 6.982
    t1 = 75.225 - 2 * t2
    for q in [(0.1, 0.4), (-0.5, -1.3), (0.0, 2.5)]:
        c = np.cos(q[1])
        expected = [[t1 + 2 * t2 * c, t3 + t2 * c], [t3 + t2 * c, t3]]
        np.testing.assert_allclose(mass_matrix(p, q), expected, rtol=1e-13)
    # Coriolis uses the same theta2: C = theta2 sin q2 [[-2 dq2, -dq2], [dq1, 0]]
    q, dq = (0.2, 0.7), (1.3, -0.4)
    h = t2 * np.sin(q[1])
    np.testing.assert_allclose(
        coriolis_matrix(p, q, dq), h * np.array([[-2 * dq[1], -dq[1]], [dq[0], 0.0]]), rtol=1e-13
    )
    # gravity and kinematics keep Table 1 values
    for k, v in TABLE1.items():
        assert getattr(p, k) == v
    np.testing.assert_allclose(gravity_vector(p, q), gravity_vector(BodyParams(), q), rtol=1e-15)


def test_body_from_config_partial_keys():
    p = body_from_config("heavy", {"m1": 30.0, "c2": 0.4})
    assert p.m1 == 30.0 and p.c2 == 0.4 and p.m2 == TABLE1["m2"] and p.name == "heavy"
    assert p.inertia_override is None
    j1p = p.j1 + 30.0 * p.c1**2
    j2p = p.j2 + p.m2 * 0.4**2
    assert mass_matrix(p, (0, 0))[1, 1] == pytest.approx(j2p, rel=1e-14)
    assert mass_matrix(p, (0, 0))[0, 0] == pytest.approx(j1p + j2p + p.m2 * (p.l1**2 + 2 * p.l1 * 0.4), rel=1e-14)


# ----------------------------------------------------------------------------- Lagrangian


def test_forward_dynamics_matches_independent_lagrangian(rng):
    p = BodyParams()
    X, TAU = _random_states(rng, 25)
    for x, tau in zip(X, TAU):
        ddq_ref, M_ref = ref_lagrangian_ddq(P, x, tau)
        np.testing.assert_allclose(mass_matrix(p, x[:2]), M_ref, rtol=1e-10)
        xd = forward_dynamics(p, x, tau)
        np.testing.assert_allclose(xd[:2], x[2:], rtol=0, atol=0)
        np.testing.assert_allclose(xd[2:], ddq_ref, rtol=1e-6, atol=1e-6)


def test_gravity_vector_is_gradient_of_potential(rng):
    p = BodyParams()
    h = 1e-6
    for q in rng.uniform(-1, 1, size=(10, 2)):
        grad = [(ref_potential(P, q + h * e) - ref_potential(P, q - h * e)) / (2 * h) for e in np.eye(2)]
        np.testing.assert_allclose(gravity_vector(p, q), grad, rtol=1e-7, atol=1e-6)


def _rk4(f, x0, dt, n):
    x = np.array(x0, dtype=float)
    out = [x.copy()]
    for _ in range(n):
        k1 = f(x)
        k2 = f(x + 0.5 * dt * k1)
        k3 = f(x + 0.5 * dt * k2)
        k4 = f(x + dt * k3)
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        out.append(x.copy())
    return np.array(out)


def _theta_energy(p, x):
    """T + V with T = 1/2 dq^T M dq from the constants (theta1, theta2, theta3) written
    by hand (Table 1 via parallel axis, or the authors' M(0)), V from link heights."""
    if p.inertia_override is None:
        M = _hand_mass_matrix(x[1])
    else:
        t1, t2, t3 = p.inertia_override
        c = np.cos(x[1])
        M = np.array([[t1 + 2 * t2 * c, t3 + t2 * c], [t3 + t2 * c, t3]])
    return 0.5 * x[2:] @ M @ x[2:] + ref_potential(P, x[:2])


@pytest.mark.parametrize("body", _bodies(), ids=lambda b: b.name)
def test_energy_conservation_unforced(body):
    # Falls from a small offset with tau = 0: T + V must stay constant.
    dt, n = 5e-4, 2400  # 1.2 s
    traj = _rk4(lambda x: forward_dynamics(body, x, (0.0, 0.0)), [0.03, -0.05, 0.0, 0.1], dt, n)
    E = np.array([_theta_energy(body, x) for x in traj])
    T = np.array([0.5 * x[2:] @ mass_matrix(body, x[:2]) @ x[2:] for x in traj])
    assert T.max() > 10.0, "the pendulum must actually move for the test to mean anything"
    assert np.max(np.abs(E - E[0])) < 1e-6 * T.max()
    if body.inertia_override is None:
        # the complex-step kinetic energy agrees with dq^T M dq / 2
        for x in traj[::400]:
            assert ref_kinetic(P, x[:2], x[2:]) == pytest.approx(
                0.5 * x[2:] @ mass_matrix(body, x[:2]) @ x[2:], rel=1e-12
            )


# ----------------------------------------------------------------------------- CoM kinematics


def test_com_position_mass_weighted(rng):
    p = BodyParams()
    Q = rng.uniform(-1.5, 1.5, size=(20, 2))
    rx, rz = com_position(p, Q[:, 0], Q[:, 1])
    ref = np.array([ref_com(P, a, b) for a, b in Q])
    np.testing.assert_allclose(rx, ref[:, 0], rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(rz, ref[:, 1], rtol=1e-13, atol=1e-15)


def test_com_jacobian_finite_difference(rng):
    p = BodyParams()
    Q = rng.uniform(-1.5, 1.5, size=(20, 2))
    J = com_jacobian(p, Q[:, 0], Q[:, 1])
    assert J.shape == (2, 2, 20)
    h = 1e-6
    for k, q in enumerate(Q):
        for j, e in enumerate(np.eye(2)):
            col = (ref_com(P, *(q + h * e)) - ref_com(P, *(q - h * e))) / (2 * h)
            np.testing.assert_allclose(J[:, j, k], col, atol=1e-9)


def test_com_jacobian_dot_finite_difference(rng):
    p = BodyParams()
    X, _ = _random_states(rng, 20)
    h = 1e-6
    for q1, q2, dq1, dq2 in X:
        Jd = com_jacobian_dot(p, q1, q2, dq1, dq2)
        # along q(t) = q + t dq: dJ/dt = (J(q + h dq) - J(q - h dq)) / 2h
        fd = (com_jacobian(p, q1 + h * dq1, q2 + h * dq2) - com_jacobian(p, q1 - h * dq1, q2 - h * dq2)) / (2 * h)
        np.testing.assert_allclose(Jd, fd, atol=1e-8)


def test_com_acceleration_second_difference():
    p = BodyParams()
    # smooth trajectory with analytic derivatives
    A1, w1, f1 = 0.4, 3.1, 0.3
    A2, w2, f2 = -0.7, 5.3, 1.1
    t = np.linspace(0.0, 2.0, 17)
    q1, dq1, ddq1 = A1 * np.sin(w1 * t + f1), A1 * w1 * np.cos(w1 * t + f1), -A1 * w1**2 * np.sin(w1 * t + f1)
    q2, dq2, ddq2 = A2 * np.sin(w2 * t + f2), A2 * w2 * np.cos(w2 * t + f2), -A2 * w2**2 * np.sin(w2 * t + f2)
    ax, az = com_acceleration(p, q1, q2, dq1, dq2, ddq1, ddq2)

    def r(tt):
        return np.array(ref_com(P, A1 * np.sin(w1 * tt + f1), A2 * np.sin(w2 * tt + f2)))

    h = 1e-4
    fd = (r(t + h) - 2 * r(t) + r(t - h)) / h**2
    assert np.max(np.abs(fd)) > 1.0  # non-trivial accelerations
    np.testing.assert_allclose(ax, fd[0], atol=2e-5)
    np.testing.assert_allclose(az, fd[1], atol=2e-5)


# ----------------------------------------------------------------------------- linearisation


def _fd_jacobians(body, h=1e-6):
    x0, u0 = np.zeros(4), np.zeros(2)
    A = np.column_stack(
        [(forward_dynamics(body, x0 + h * e, u0) - forward_dynamics(body, x0 - h * e, u0)) / (2 * h) for e in np.eye(4)]
    )
    B = np.column_stack(
        [(forward_dynamics(body, x0, u0 + h * e) - forward_dynamics(body, x0, u0 - h * e)) / (2 * h) for e in np.eye(2)]
    )
    return A, B


@pytest.mark.parametrize("body", _bodies(), ids=lambda b: b.name)
def test_linearize_matches_finite_difference(body):
    A, B = linearize(body)
    Afd, Bfd = _fd_jacobians(body)
    np.testing.assert_allclose(A, Afd, rtol=1e-7, atol=1e-7)
    np.testing.assert_allclose(B, Bfd, rtol=1e-7, atol=1e-9)
    np.testing.assert_allclose(B[2:], np.linalg.inv(mass_matrix(body, (0, 0))), rtol=1e-12)


def test_linearize_independent_of_library_dynamics():
    # FD Jacobian of the independent Lagrangian at the upright posture (Table 1)
    A, B = linearize(BodyParams())
    # outer step 1e-3: the inner central differences (step 1e-6) carry ~1e-8 of
    # rounding noise, which a smaller outer step would amplify
    h = 1e-3
    Afd = np.column_stack(
        [
            (ref_lagrangian_ddq(P, h * e, (0, 0))[0] - ref_lagrangian_ddq(P, -h * e, (0, 0))[0]) / (2 * h)
            for e in np.eye(4)
        ]
    )
    np.testing.assert_allclose(A[2:], Afd, rtol=2e-5, atol=1e-4)


@pytest.mark.parametrize("body", _bodies(), ids=lambda b: b.name)
def test_open_loop_has_two_unstable_real_poles(body):
    ev = np.linalg.eigvals(linearize(body)[0])
    assert np.all(np.abs(ev.imag) < 1e-9)
    assert np.sum(ev.real > 1e-6) == 2
    # the spectrum of [[0, I], [S, 0]] is symmetric: +-lambda
    np.testing.assert_allclose(np.sort(ev.real), np.sort(-ev.real), rtol=1e-10)


# ----------------------------------------------------------------------------- outputs


@pytest.mark.parametrize("body", _bodies(), ids=lambda b: b.name)
def test_output_matrices_finite_difference(body):
    C, D = output_matrices(body)
    assert C.shape == (2, 4) and D.shape == (2, 2)

    def y1(x, tau):
        ddq = forward_dynamics(body, x, tau)[2:]
        ax, _ = com_acceleration(body, x[0], x[1], x[2], x[3], ddq[0], ddq[1])
        return -body.m * ax

    h = 1e-6
    x0, u0 = np.zeros(4), np.zeros(2)
    C1 = [(y1(x0 + h * e, u0) - y1(x0 - h * e, u0)) / (2 * h) for e in np.eye(4)]
    D1 = [(y1(x0, u0 + h * e) - y1(x0, u0 - h * e)) / (2 * h) for e in np.eye(2)]
    np.testing.assert_allclose(C[0], C1, rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(D[0], D1, rtol=1e-6, atol=1e-9)
    # y2 = tau1
    np.testing.assert_array_equal(C[1], np.zeros(4))
    np.testing.assert_array_equal(D[1], [1.0, 0.0])


# ----------------------------------------------------------------------------- single pendulum


def test_single_from_body_parallel_axis():
    sip = single_from_body(BodyParams())
    m = P["m1"] + P["m2"]
    c = (P["m1"] * P["c1"] + P["m2"] * (P["l1"] + P["c2"])) / m
    # inertia of the rigid (q2 = 0) body about the ankle, then moved to the CoM
    j_ankle = P["j1"] + P["m1"] * P["c1"] ** 2 + P["j2"] + P["m2"] * (P["l1"] + P["c2"]) ** 2
    assert sip.m == pytest.approx(m, rel=1e-14)
    assert sip.c == pytest.approx(c, rel=1e-14)
    assert sip.j == pytest.approx(j_ankle - m * c**2, rel=1e-12)
    assert sip.j_pivot == pytest.approx(j_ankle, rel=1e-12)
    # the locked DIP's M11(q=0) is the same ankle inertia
    assert mass_matrix(BodyParams(), (0, 0))[0, 0] == pytest.approx(j_ankle, rel=1e-12)
    assert sip.g == P["g"]


def test_single_params_linearize_and_high_frequency_limit():
    sip = SingleParams(m=70.0, c=0.9, j=10.0)
    jp = 10.0 + 70.0 * 0.81
    assert sip.j_pivot == pytest.approx(jp, rel=1e-14)
    A, B = sip.linearize()

    # eq. (11): j' q'' - m g c sin q = tau; finite-difference Jacobian at 0
    def f(x, tau):
        return np.array([x[1], (tau + 70.0 * 9.81 * 0.9 * np.sin(x[0])) / jp])

    h = 1e-6
    Afd = np.column_stack([(f(h * e, 0) - f(-h * e, 0)) / (2 * h) for e in np.eye(2)])
    Bfd = (f(np.zeros(2), h) - f(np.zeros(2), -h)) / (2 * h)
    np.testing.assert_allclose(A, Afd, rtol=1e-8, atol=1e-12)
    np.testing.assert_allclose(B[:, 0], Bfd, rtol=1e-8, atol=1e-12)
    hf = sip.ip_high_frequency()
    assert hf == pytest.approx(0.9 + 10.0 / (70.0 * 0.9), rel=1e-14)
    assert hf == pytest.approx(jp / (70.0 * 0.9), rel=1e-13)
    assert hf > sip.c
    table = single_from_body(BodyParams())
    assert table.ip_high_frequency() > table.c


@pytest.mark.parametrize("body", _bodies() + [body_from_config("heavy", {"m1": 30.0, "c2": 0.4})], ids=lambda b: b.name)
def test_body_params_dict_round_trip(body):
    """as_dict -> JSON -> from_dict gives the same body (the gains JSON carries the body this way)."""
    d = json.loads(json.dumps(body.as_dict()))
    back = BodyParams.from_dict(d)
    assert back == body
    np.testing.assert_array_equal(back.kernel_constants(), body.kernel_constants())
    assert back.com_height_upright == body.com_height_upright


def test_kernel_constants_are_theta_and_gravity_by_hand():
    """The five constants handed to the compiled loop, from Table 1 by hand (App. 2)."""
    j1p = P["j1"] + P["m1"] * P["c1"] ** 2
    j2p = P["j2"] + P["m2"] * P["c2"] ** 2
    expected = [
        j1p + j2p + P["m2"] * P["l1"] ** 2,
        P["m2"] * P["l1"] * P["c2"],
        j2p,
        P["g"] * (P["m1"] * P["c1"] + P["m2"] * P["l1"]),
        P["g"] * P["m2"] * P["c2"],
    ]
    np.testing.assert_allclose(BodyParams().kernel_constants(), expected, rtol=1e-14)
    a = body_from_config("authors_code", {"mass_matrix_upright": AUTHORS_M0}).kernel_constants()
    np.testing.assert_allclose(a[:3], [75.225 - 2 * (19.197 - 6.982), 19.197 - 6.982, 6.982], rtol=1e-13)
    np.testing.assert_allclose(a[3:], expected[3:], rtol=1e-14)


def test_body_from_config_rejects_unknown_key():
    with pytest.raises(ValueError, match="unknown key"):
        body_from_config("bad", {"m3": 1.0})


def test_linearize_and_outputs_memoised_read_only():
    # one set of matrices per (frozen, hashable) body, shared between callers: equal bodies get the same
    # arrays, and writing into them raises instead of changing every later design
    a, b = BodyParams(), BodyParams()
    assert linearize(a)[0] is linearize(b)[0] and output_matrices(a)[1] is output_matrices(b)[1]
    for M in (*linearize(a), *output_matrices(a)):
        with pytest.raises(ValueError):
            M[0, 0] = 1.0
