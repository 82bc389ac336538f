"""Double inverted pendulum model (Fig. 1, Table 1, Appendices 2 and 3).

Conventions follow the paper: ``q1`` is the ankle angle of link 1 measured from
upright, ``q2`` the hip angle of link 2 relative to link 1, the state is
``x = [q1, q2, dq1, dq2]`` and the joint torques are ``tau = [tau1, tau2]``.
The equations of motion are eq. (1), ``M(q) ddq + C(q, dq) dq + G(q) = tau``,
with the matrices of Appendix 2.

The mass matrix is written with three inertial constants,

    M11 = theta1 + 2 theta2 cos q2,  M12 = theta3 + theta2 cos q2,  M22 = theta3,

``theta1 = j1' + j2' + m2 l1^2``, ``theta2 = m2 l1 c2``, ``theta3 = j2'`` (``j'`` is
the inertia about the link's proximal joint). The Coriolis matrix of App. 2 is
the one these constants imply (it is ``theta2 sin q2`` times the matrix printed
there), so overriding the constants (the ``authors_code`` body model) changes
``M`` and ``C`` consistently. Gravity and the centre-of-mass kinematics depend
only on masses, lengths and CoM distances.

This module is the one place the physics lives: the simulator
(:mod:`dipbalance.core.simulate`) and the closed form
(:mod:`dipbalance.core.closed_form`) both take their constants and outputs from here.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

__all__ = [
    "BodyParams",
    "SingleParams",
    "body_from_config",
    "mass_matrix",
    "coriolis_matrix",
    "gravity_vector",
    "forward_dynamics",
    "com_position",
    "com_jacobian",
    "com_jacobian_dot",
    "com_acceleration",
    "linearize",
    "output_matrices",
    "single_from_body",
]

_PHYSICAL = ("m1", "m2", "l1", "l2", "c1", "c2", "j1", "j2", "g")


@dataclass(frozen=True)
class BodyParams:
    """Lumped parameters of the double inverted pendulum (Table 1).

    Parameters
    ----------
    m1, m2 : float
        Link masses (kg).
    l1, l2 : float
        Link lengths (m).
    c1, c2 : float
        Centre-of-mass distance of link 1 from the ankle and of link 2 from
        the hip (m); ``l_c1`` and ``l_c2`` of Appendix 2.
    j1, j2 : float
        Moments of inertia about each link's own centre of mass (kg m^2).
    g : float
        Gravitational acceleration (m/s^2).
    inertia_override : tuple of 3 floats or None
        ``(theta1, theta2, theta3)`` replacing the mass-matrix constants
        derived from Table 1 (see module docstring); ``None`` uses Table 1.
    name : str
        Name of the body model in the config (e.g. ``table1``).
    """

    m1: float = 26.30
    m2: float = 42.88
    l1: float = 0.867
    l2: float = 0.851
    c1: float = 0.589
    c2: float = 0.332
    j1: float = 1.400
    j2: float = 2.227
    g: float = 9.81
    inertia_override: tuple[float, float, float] | None = None
    name: str = "table1"

    @property
    def m(self) -> float:
        """Total mass ``m = m1 + m2`` (kg)."""
        return self.m1 + self.m2

    @property
    def mass_fractions(self) -> tuple[float, float]:
        """``(M1, M2) = (m1/m, m2/m)`` of Appendix 2."""
        return self.m1 / self.m, self.m2 / self.m

    @property
    def theta(self) -> tuple[float, float, float]:
        """Mass-matrix constants ``(theta1, theta2, theta3)`` in kg m^2."""
        if self.inertia_override is not None:
            return tuple(float(v) for v in self.inertia_override)
        j1p = self.j1 + self.m1 * self.c1**2
        j2p = self.j2 + self.m2 * self.c2**2
        return (j1p + j2p + self.m2 * self.l1**2, self.m2 * self.l1 * self.c2, j2p)

    @property
    def gravity_constants(self) -> tuple[float, float]:
        """``(a1, a2) = (g (m1 c1 + m2 l1), g m2 c2)`` so that
        ``G = -[a1 sin q1 + a2 sin(q1+q2), a2 sin(q1+q2)]`` (App. 2)."""
        return (self.g * (self.m1 * self.c1 + self.m2 * self.l1), self.g * self.m2 * self.c2)

    @property
    def com_height_upright(self) -> float:
        """CoM height above the ankle at ``q = 0`` (m); about 0.967 for Table 1."""
        M1, M2 = self.mass_fractions
        return M1 * self.c1 + M2 * (self.l1 + self.c2)

    def kernel_constants(self) -> np.ndarray:
        """The five constants ``[theta1, theta2, theta3, a1, a2]`` that fully
        determine the dynamics of eq. (1); passed to the compiled step loop."""
        return np.array([*self.theta, *self.gravity_constants], dtype=float)

    def as_dict(self) -> dict:
        """Plain-Python description (for metadata and JSON)."""
        d = {k: float(getattr(self, k)) for k in _PHYSICAL}
        d["name"] = self.name
        d["inertia_override"] = None if self.inertia_override is None else [float(v) for v in self.inertia_override]
        return d

    @classmethod
    def from_dict(cls, d: Mapping) -> BodyParams:
        """Inverse of :meth:`as_dict`."""
        kw = {k: float(d[k]) for k in _PHYSICAL}
        ov = d.get("inertia_override")
        return cls(
            **kw, inertia_override=None if ov is None else tuple(float(v) for v in ov), name=d.get("name", "body")
        )


def body_from_config(name: str, spec: Mapping) -> BodyParams:
    """Build a :class:`BodyParams` from one entry of ``config['body_models']``.

    ``spec`` holds any of the Table 1 keys (``m1`` ... ``g``; missing keys keep
    Table 1 values) and optionally ``mass_matrix_upright``, the 2x2 upright
    mass matrix ``M(0)`` to impose. ``M(0) = [[t1 + 2 t2, t3 + t2], [t3 + t2, t3]]``
    gives ``theta3 = M22``, ``theta2 = M12 - M22``, ``theta1 = M11 - 2 theta2``.
    """
    unknown = sorted(set(spec) - set(_PHYSICAL) - {"mass_matrix_upright"})
    if unknown:
        raise ValueError(
            f"body_models.{name}: unknown key(s) {unknown}; allowed: {sorted(_PHYSICAL)} and mass_matrix_upright"
        )
    kw = {k: float(spec[k]) for k in _PHYSICAL if k in spec}
    override = None
    m0 = spec.get("mass_matrix_upright")
    if m0 is not None:
        m0 = np.asarray(m0, dtype=float)
        t3 = m0[1, 1]
        t2 = m0[0, 1] - t3
        override = (float(m0[0, 0] - 2 * t2), float(t2), float(t3))
    return BodyParams(**kw, inertia_override=override, name=name)


def mass_matrix(p: BodyParams, q: Sequence[float]) -> np.ndarray:
    """Inertia matrix ``M(q)`` of eq. (1) / Appendix 2."""
    t1, t2, t3 = p.theta
    c2 = np.cos(q[1])
    return np.array([[t1 + 2 * t2 * c2, t3 + t2 * c2], [t3 + t2 * c2, t3]])


def coriolis_matrix(p: BodyParams, q: Sequence[float], dq: Sequence[float]) -> np.ndarray:
    """Coriolis/centrifugal matrix ``C(q, dq)`` of Appendix 2:
    ``m2 l1 lc2 sin q2 [[-2 dq2, -dq2], [dq1, 0]]``."""
    h = p.theta[1] * np.sin(q[1])
    return h * np.array([[-2 * dq[1], -dq[1]], [dq[0], 0.0]])


def gravity_vector(p: BodyParams, q: Sequence[float]) -> np.ndarray:
    """Gravitational torques ``G(q)`` of Appendix 2."""
    a1, a2 = p.gravity_constants
    s12 = np.sin(q[0] + q[1])
    return -np.array([a1 * np.sin(q[0]) + a2 * s12, a2 * s12])


def forward_dynamics(p: BodyParams, x: Sequence[float], tau: Sequence[float]) -> np.ndarray:
    """State derivative ``dx/dt`` of eq. (2).

    Solves eq. (1) for the accelerations: ``ddq = M^-1 (tau - C dq - G)``.
    (Eq. (2) as printed puts ``tau`` inside the bracket with a minus sign, which
    contradicts eq. (1); eq. (1) is used.)
    """
    x = np.asarray(x, dtype=float)
    q, dq = x[:2], x[2:]
    rhs = np.asarray(tau, dtype=float) - coriolis_matrix(p, q, dq) @ dq - gravity_vector(p, q)
    return np.concatenate([dq, np.linalg.solve(mass_matrix(p, q), rhs)])


def com_position(p: BodyParams, q1, q2) -> tuple[np.ndarray, np.ndarray]:
    """Whole-body CoM position ``(r_x, r_z)`` relative to the ankle (App. 2).

    ``r_x = -(M1 c1 sin q1 + M2 (l1 sin q1 + c2 sin(q1+q2)))``,
    ``r_z = M1 c1 cos q1 + M2 (l1 cos q1 + c2 cos(q1+q2))``; the Jacobian of
    this position is ``J_CoM`` of Appendix 2. Accepts arrays.
    """
    M1, M2 = p.mass_fractions
    q1 = np.asarray(q1, dtype=float)
    th2 = q1 + np.asarray(q2, dtype=float)
    rx = -(M1 * p.c1 * np.sin(q1) + M2 * (p.l1 * np.sin(q1) + p.c2 * np.sin(th2)))
    rz = M1 * p.c1 * np.cos(q1) + M2 * (p.l1 * np.cos(q1) + p.c2 * np.cos(th2))
    return rx, rz


def com_jacobian(p: BodyParams, q1, q2) -> np.ndarray:
    """``J_CoM`` of Appendix 2, shape ``(2, 2, ...)`` (rows x/z, columns q1/q2)."""
    M1, M2 = p.mass_fractions
    q1 = np.asarray(q1, dtype=float)
    th2 = q1 + np.asarray(q2, dtype=float)
    j11 = M1 * p.c1 * np.cos(q1) + M2 * (p.l1 * np.cos(q1) + p.c2 * np.cos(th2))
    j21 = M1 * p.c1 * np.sin(q1) + M2 * (p.l1 * np.sin(q1) + p.c2 * np.sin(th2))
    j12 = M2 * p.c2 * np.cos(th2)
    j22 = M2 * p.c2 * np.sin(th2)
    return -np.array([[j11, j12], [j21, j22]])


def com_jacobian_dot(p: BodyParams, q1, q2, dq1, dq2) -> np.ndarray:
    """Time derivative ``dJ_CoM/dt`` of Appendix 2, shape ``(2, 2, ...)``."""
    M1, M2 = p.mass_fractions
    q1 = np.asarray(q1, dtype=float)
    dq1 = np.asarray(dq1, dtype=float)
    th2 = q1 + np.asarray(q2, dtype=float)
    dth2 = dq1 + np.asarray(dq2, dtype=float)
    d11 = M1 * p.c1 * dq1 * np.sin(q1) + M2 * (p.l1 * dq1 * np.sin(q1) + p.c2 * dth2 * np.sin(th2))
    d12 = M2 * p.c2 * dth2 * np.sin(th2)
    d21 = -M1 * p.c1 * dq1 * np.cos(q1) - M2 * (p.l1 * dq1 * np.cos(q1) + p.c2 * dth2 * np.cos(th2))
    d22 = -M2 * p.c2 * dth2 * np.cos(th2)
    return np.array([[d11, d12], [d21, d22]])


def com_acceleration(p: BodyParams, q1, q2, dq1, dq2, ddq1, ddq2) -> tuple[np.ndarray, np.ndarray]:
    """CoM acceleration of eq. (8), ``r'' = [dJ_CoM, J_CoM] dx/dt``, accepting arrays.

    With ``b1 = M1 c1 + M2 l1``, ``b2 = M2 c2`` and ``th = q1 + q2`` the product
    expands to ``r''_x = -(b1 (cos q1 ddq1 - sin q1 dq1^2) + b2 (cos th ddth - sin th dth^2))``,
    ``r''_z = -(b1 (sin q1 ddq1 + cos q1 dq1^2) + b2 (sin th ddth + cos th dth^2))``,
    evaluated with each sine and cosine once (a trial has 50,000 samples);
    the tests compare it with :func:`com_jacobian` / :func:`com_jacobian_dot`
    and with finite differences of :func:`com_position`.
    """
    M1, M2 = p.mass_fractions
    b1, b2 = M1 * p.c1 + M2 * p.l1, M2 * p.c2
    q1, dq1, ddq1 = (np.asarray(v, dtype=float) for v in (q1, dq1, ddq1))
    th = q1 + np.asarray(q2, dtype=float)
    dth = dq1 + np.asarray(dq2, dtype=float)
    ddth = ddq1 + np.asarray(ddq2, dtype=float)
    s1, c1, s12, c12 = np.sin(q1), np.cos(q1), np.sin(th), np.cos(th)
    v1, v12 = dq1 * dq1, dth * dth
    ax = -(b1 * (c1 * ddq1 - s1 * v1) + b2 * (c12 * ddth - s12 * v12))
    az = -(b1 * (s1 * ddq1 + c1 * v1) + b2 * (s12 * ddth + c12 * v12))
    return ax, az


def _read_only(*arrays: np.ndarray) -> tuple[np.ndarray, ...]:
    for a in arrays:
        a.setflags(write=False)
    return arrays


@lru_cache(maxsize=64)
def linearize(p: BodyParams) -> tuple[np.ndarray, np.ndarray]:
    """``A_lin`` and ``B_lin`` of eq. (4) / Appendix 3 in closed form.

    ``A_lin = [[0, I], [-M(0)^-1 dG/dq, 0]]`` and ``B_lin = [[0], [M(0)^-1]]``
    with ``dG/dq|_0 = -g [[m1 c1 + m2 (l1 + c2), m2 c2], [m2 c2, m2 c2]]``.
    Appendix 3 prints ``+M^-1 dG/dq``, which with its own ``dG/dq`` would make
    the upright posture stable; the sign here is the one eq. (1) implies and is
    checked against a finite-difference Jacobian of :func:`forward_dynamics`.

    Memoised per body (a frozen dataclass): every closed-loop design of a fit needs the same matrices; they
    are returned read-only, shared between callers.
    """
    a1, a2 = p.gravity_constants
    dG = -np.array([[a1 + a2, a2], [a2, a2]])
    Minv = np.linalg.inv(mass_matrix(p, (0.0, 0.0)))
    A = np.zeros((4, 4))
    A[:2, 2:] = np.eye(2)
    A[2:, :2] = -Minv @ dG
    B = np.zeros((4, 2))
    B[2:, :] = Minv
    return _read_only(A, B)


@lru_cache(maxsize=64)
def output_matrices(p: BodyParams) -> tuple[np.ndarray, np.ndarray]:
    """Linearised outputs ``y = C x + D tau`` of Appendix 4.

    ``y1 = -F_x = -m r''_x = J_y1 dx/dt`` and ``y2 = tau1``, so
    ``C = [J_y1 A_lin; 0]`` and ``D = [J_y1 B_lin; [1, 0]]`` with
    ``J_y1 = -m [1, 0] [dJ_CoM(0), J_CoM(0)]`` (``dJ_CoM(0) = 0``). Memoised and read-only, as
    :func:`linearize`.
    """
    A, B = linearize(p)
    J0 = com_jacobian(p, 0.0, 0.0)
    Jy1 = np.concatenate([np.zeros(2), -p.m * J0[0]])
    C = np.vstack([Jy1 @ A, np.zeros(4)])
    D = np.vstack([Jy1 @ B, [1.0, 0.0]])
    return _read_only(C, D)


@dataclass(frozen=True)
class SingleParams:
    """Single inverted pendulum of Appendix 1 (eq. 11).

    Parameters
    ----------
    m : float
        Mass (kg).
    c : float
        CoM distance from the ankle pivot (m).
    j : float
        Centroidal moment of inertia (kg m^2); ``j' = j + m c^2``.
    g : float
        Gravitational acceleration (m/s^2).
    """

    m: float
    c: float
    j: float
    g: float = 9.81

    @property
    def j_pivot(self) -> float:
        """Inertia about the ankle ``j' = j + m c^2``."""
        return self.j + self.m * self.c**2

    def linearize(self) -> tuple[np.ndarray, np.ndarray]:
        """``j' q'' - m g c q = tau`` as ``A = [[0, 1], [mgc/j', 0]]``, ``B = [[0], [1/j']]``."""
        return (
            np.array([[0.0, 1.0], [self.m * self.g * self.c / self.j_pivot, 0.0]]),
            np.array([[0.0], [1.0 / self.j_pivot]]),
        )

    def ip_high_frequency(self) -> float:
        """High-frequency limit ``c + j/(m c)`` of Appendix 1 (m)."""
        return self.c + self.j / (self.m * self.c)


def single_from_body(p: BodyParams) -> SingleParams:
    """Lump the two links of ``p`` into one rigid body at upright (App. 1).

    Mass ``m1 + m2``, CoM height of the upright DIP, and the centroidal inertia
    of the rigid union (parallel-axis theorem on each link).
    """
    c = p.com_height_upright
    j = p.j1 + p.m1 * (p.c1 - c) ** 2 + p.j2 + p.m2 * (p.l1 + p.c2 - c) ** 2
    return SingleParams(m=p.m, c=c, j=j, g=p.g)
