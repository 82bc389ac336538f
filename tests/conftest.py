"""Shared fixtures and independent reference computations for the dipbalance tests.

Everything here is written from the paper (Table 1, Fig. 1, Appendix 2) and
first principles, *not* from the library: the link geometry, the Lagrangian and
the Table 1 numbers are typed in again so that the tests compare the library
with an independent derivation.
"""

from __future__ import annotations

import numpy as np
import pytest

# Table 1 of the paper, typed in from the printed table.
TABLE1 = dict(m1=26.30, m2=42.88, l1=0.867, l2=0.851, c1=0.589, c2=0.332, j1=1.400, j2=2.227, g=9.81)

# Upright mass matrix that the authors' code imposes (config body model "authors_code").
AUTHORS_M0 = [[75.225, 19.197], [19.197, 6.982]]


@pytest.fixture
def rng():
    return np.random.default_rng(20210608)


# ---------------------------------------------------------------------------
# Independent rigid-body mechanics of the two-link pendulum (Fig. 1).
# ---------------------------------------------------------------------------


def link_coms(P, q1, q2):
    """CoM positions of link 1 and link 2 (x forward, z up, ankle at origin).

    Fig. 1: q1 from vertical, q2 relative to link 1; positive angles lean the
    body backwards (-x), as in Appendix 2's ``J_CoM``.
    """
    p1 = np.array([-P["c1"] * np.sin(q1), P["c1"] * np.cos(q1)])
    p2 = np.array([-P["l1"] * np.sin(q1) - P["c2"] * np.sin(q1 + q2), P["l1"] * np.cos(q1) + P["c2"] * np.cos(q1 + q2)])
    return p1, p2


def ref_com(P, q1, q2):
    p1, p2 = link_coms(P, q1, q2)
    return (P["m1"] * p1 + P["m2"] * p2) / (P["m1"] + P["m2"])


def ref_kinetic(P, q, dq):
    """Kinetic energy; link CoM velocities by complex-step differentiation of
    the positions along ``dq`` (exact to rounding), rotational part from the
    link angular velocities ``dq1`` and ``dq1 + dq2``."""
    q = np.asarray(q, dtype=float)
    dq = np.asarray(dq, dtype=float)
    h = 1e-30
    qc = q + 1j * h * dq
    p1, p2 = link_coms(P, qc[0], qc[1])
    v1, v2 = p1.imag / h, p2.imag / h
    w1, w2 = dq[0], dq[0] + dq[1]
    return 0.5 * (P["m1"] * v1 @ v1 + P["m2"] * v2 @ v2 + P["j1"] * w1**2 + P["j2"] * w2**2)


def ref_potential(P, q):
    p1, p2 = link_coms(P, q[0], q[1])
    return P["g"] * (P["m1"] * p1[1] + P["m2"] * p2[1])


def ref_lagrangian_ddq(P, x, tau, hq=1e-6):
    """Accelerations from a numerical Euler-Lagrange equation of L = T - V.

    d/dt dL/ddq - dL/dq = tau with d/dt dL/ddq = M_fd ddq + N dq, where
    M_fd = d2T/ddq2 (exact by central differences, T is quadratic in dq) and
    N dq = directional derivative of dT/ddq along dq in q (central difference).
    """
    x = np.asarray(x, dtype=float)
    q, dq = x[:2], x[2:]
    E = np.eye(2)

    def dT_ddq(qq, vv):
        # T is quadratic in vv: unit-step central differences are exact.
        return np.array([(ref_kinetic(P, qq, vv + e) - ref_kinetic(P, qq, vv - e)) / 2.0 for e in E])

    # polarisation: T(e_i + e_j) - T(e_i - e_j) = 2 M_ij
    Mfd = np.array(
        [[(ref_kinetic(P, q, E[i] + E[j]) - ref_kinetic(P, q, E[i] - E[j])) / 2.0 for j in range(2)] for i in range(2)]
    )
    Ndq = (dT_ddq(q + hq * dq, dq) - dT_ddq(q - hq * dq, dq)) / (2 * hq)

    def L(qq):
        return ref_kinetic(P, qq, dq) - ref_potential(P, qq)

    dL_dq = np.array([(L(q + hq * e) - L(q - hq * e)) / (2 * hq) for e in E])
    return np.linalg.solve(Mfd, np.asarray(tau, dtype=float) + dL_dq - Ndq), Mfd


# ---------------------------------------------------------------------------
# The tiny study (config/test/tiny.yaml), run once per test session and shared by the workflow tests
# (marker ``workflow``; `make test-fast` deselects them).
# ---------------------------------------------------------------------------


@pytest.fixture(scope="session")
def tiny_study(tmp_path_factory):
    """A project copy with the tiny study run to completion once, plus its HTML report:
    ``(workdir, config, configfile)``. Tests must not change its results (copy it first)."""
    from workflow_helpers import copy_project, load_tiny, snakemake, write_config

    wd = copy_project(tmp_path_factory.mktemp("tiny"))
    cfg = load_tiny()
    cfgfile = write_config(wd, cfg)
    snakemake(wd, "--configfile", str(cfgfile), "--cores", "2")
    snakemake(wd, "--configfile", str(cfgfile), "--cores", "1", "--report", "results/report.html")
    return wd, cfg, cfgfile
