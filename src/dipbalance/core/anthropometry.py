"""Lumped double-inverted-pendulum bodies from a person's mass and height (de Leva 1996).

The paper's Table 1 and the bodies of the human groups (dos Santos 2017; the post-stroke study of
Shiozawa, Sugimoto-Dimitrova, Gruben & Hogan) are "based on the anthropometric distribution of male
subjects in the sagittal plane [17]" (de Leva P, 1996, Adjustments to Zatsiorsky-Seluyanov's segment
inertia parameters, J Biomech 29:1223-1230, Table 4, males), scaled to a mass and a height, with
"any mass and length below the ankle neglected".

The lumping, written out (every length a fraction of de Leva's mean male stature, 1741 mm, times
the height; masses fractions of the body mass):

* link 1 (ankle to hip): both shanks (knee joint centre to sphyrion, 440.3 mm, CoM 43.95 % from the
  knee, radius of gyration 24.6 %) below both thighs (hip to knee joint centre, 422.2 mm, CoM 40.95 %
  from the hip, 32.9 %); ``l1 = 440.3 + 422.2 = 862.5`` mm;
* link 2 (hip upwards): the trunk (cervicale to mid-hip, 603.3 mm, CoM 51.38 % from cervicale,
  30.6 %) below the head (vertex to cervicale, 242.9 mm, CoM 50.02 % from the vertex, 31.5 %),
  ``l2 = 603.3 + 242.9 = 846.2`` mm, and both arms hanging by the sides from a shoulder joint
  515.5 mm above the hips: upper arm (281.7 mm, CoM 57.72 % from the shoulder, 26.9 %), forearm
  (268.9 mm, 45.74 %, 26.5 %), hand (wrist to 3rd metacarpale, 86.2 mm, 79.00 %, 51.3 %);
* ``c1`` from the ankle, ``c2`` from the hip; ``j1``, ``j2`` about each link's own CoM (each
  segment's ``m r^2`` plus the parallel-axis term); the radii of gyration are de Leva's for
  flexion-extension (rotation about the transverse axis, the sagittal-plane motion).

The shoulder height (515.5 mm above the hip joint centres of the 1741-mm male) is not a length of
de Leva's table: it is the one value, found from the published bodies, that makes this lumping
reproduce every body of the post-stroke and dos Santos groups to rounding error (1e-14 relative;
tests/test_anthropometry.py). The paper's Table 1 ("71 kg and 1.75 m") is this lumping at 1.75 m
and a mass of 71.127-71.133 kg, to every printed digit; at exactly 71 kg the lengths still round to
Table 1, the masses and inertias are 0.16-0.19 % lower (m1 26.256, m2 42.799, j1 1.398, j2 2.223).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

from .model import BodyParams, body_from_config

__all__ = [
    "mass_from_height",
    "Segment",
    "DE_LEVA_STATURE_MM",
    "SHOULDER_ABOVE_HIP_MM",
    "DE_LEVA_MALE",
    "body_from_anthropometry",
    "body_from_spec",
]

#: Stature of de Leva's (1996) mean male subject (mm), the scale of every length below.
DE_LEVA_STATURE_MM = 1741.0
#: Height of the shoulder joint centre above the hip joint centres (mm, at 1741 mm stature).
SHOULDER_ABOVE_HIP_MM = 515.5


@dataclass(frozen=True)
class Segment:
    """One segment of de Leva (1996) Table 4 (males).

    Attributes
    ----------
    length_mm : float
        Length between the segment's end points at 1741 mm stature (mm).
    mass_fraction : float
        Mass as a fraction of the body mass.
    com_fraction : float
        CoM distance from the proximal (upper) end point, as a fraction of the length.
    gyration_fraction : float
        Radius of gyration about the transverse axis through the CoM, as a fraction of the length.
    """

    length_mm: float
    mass_fraction: float
    com_fraction: float
    gyration_fraction: float


#: The segments of the lumped model (de Leva 1996, Table 4, males; one side for the paired ones).
DE_LEVA_MALE = {
    "head": Segment(242.9, 0.0694, 0.5002, 0.315),  # vertex - cervicale
    "trunk": Segment(603.3, 0.4346, 0.5138, 0.306),  # cervicale - mid-hip
    "upper_arm": Segment(281.7, 0.0271, 0.5772, 0.269),  # shoulder - elbow joint centre
    "forearm": Segment(268.9, 0.0162, 0.4574, 0.265),  # elbow - wrist joint centre
    "hand": Segment(86.2, 0.0061, 0.7900, 0.513),  # wrist joint centre - 3rd metacarpale
    "thigh": Segment(422.2, 0.1416, 0.4095, 0.329),  # hip - knee joint centre
    "shank": Segment(440.3, 0.0433, 0.4395, 0.246),  # knee joint centre - sphyrion
}


def _lump(parts: list[tuple[float, float, float]]) -> tuple[float, float, float]:
    """``(mass, CoM height, centroidal inertia)`` of point-mass-plus-gyration parts
    ``(mass, CoM height, inertia about own CoM)`` (parallel-axis theorem)."""
    m = sum(p[0] for p in parts)
    z = sum(p[0] * p[1] for p in parts) / m
    j = sum(p[2] + p[0] * (p[1] - z) ** 2 for p in parts)
    return m, z, j


def _part(seg: Segment, count: int, mass: float, scale: float, z_proximal: float) -> tuple[float, float, float]:
    """``count`` copies of ``seg`` (lengths in mm times ``scale`` m/mm) hanging down from
    ``z_proximal`` (m above the link's base)."""
    m = count * seg.mass_fraction * mass
    length = seg.length_mm * scale
    return m, z_proximal - seg.com_fraction * length, m * (seg.gyration_fraction * length) ** 2


def mass_from_height(height_m: float, bmi: float) -> float:
    """The body mass (kg) of a person of ``height_m`` (m) with the body-mass index ``bmi`` (kg/m^2): mass =
    bmi x height^2, the definition of the index (Quetelet), for a group whose masses were not recorded."""
    return float(bmi) * float(height_m) ** 2


def body_from_anthropometry(
    mass_kg: float, height_m: float, g: float = 9.81, name: str = "anthropometric"
) -> BodyParams:
    """Lumped parameters of the double inverted pendulum (Table 1's meaning) from a body mass and height.

    The de Leva (1996) male segments (module docstring) scaled by ``height_m / 1.741`` in length and
    ``mass_kg`` in mass, lumped into link 1 (shanks and thighs, ankle to hip) and link 2 (trunk,
    head and arms by the sides, hip upwards); the feet are left out (the ankle is a pin joint).

    Parameters
    ----------
    mass_kg, height_m : float
        Body mass (kg) and height (m), both > 0.
    g : float
        Gravitational acceleration (m/s^2).
    name : str
        Name of the body model.

    Returns
    -------
    BodyParams
        ``m1, m2`` (kg), ``l1, l2`` (m), ``c1`` from the ankle and ``c2`` from the hip (m),
        ``j1, j2`` about each link's CoM (kg m^2).
    """
    if not (mass_kg > 0 and height_m > 0):
        raise ValueError(f"body: mass_kg and height_m must be > 0, got mass_kg={mass_kg!r}, height_m={height_m!r}")
    s = float(height_m) / DE_LEVA_STATURE_MM  # m per mm of de Leva's male
    t = DE_LEVA_MALE

    def part(name: str, count: int, z_proximal: float) -> tuple[float, float, float]:
        return _part(t[name], count, mass_kg, s, z_proximal)

    shank = t["shank"].length_mm * s
    l1 = shank + t["thigh"].length_mm * s
    trunk = t["trunk"].length_mm * s
    l2 = trunk + t["head"].length_mm * s
    shoulder = SHOULDER_ABOVE_HIP_MM * s
    elbow = shoulder - t["upper_arm"].length_mm * s
    wrist = elbow - t["forearm"].length_mm * s
    link1 = [part("shank", 2, shank), part("thigh", 2, l1)]
    link2 = [part("trunk", 1, trunk), part("head", 1, l2)]
    link2 += [part("upper_arm", 2, shoulder), part("forearm", 2, elbow), part("hand", 2, wrist)]
    m1, c1, j1 = _lump(link1)
    m2, c2, j2 = _lump(link2)
    return BodyParams(m1=m1, m2=m2, l1=l1, l2=l2, c1=c1, c2=c2, j1=j1, j2=j2, g=float(g), name=name)


def body_from_spec(name: str, spec: Mapping) -> BodyParams:
    """The body of a body spec: ``{mass_kg, height_m}`` (optionally ``g``) -> :func:`body_from_anthropometry`,
    any other spec (a ``body_models`` entry: Table 1 keys, ``mass_matrix_upright``) ->
    :func:`~dipbalance.core.model.body_from_config`; named ``name`` either way.

    The one code path of every stage that builds a body from a spec (the gains stage's sets, the fits of the
    recording groups), so a body given by mass and height is the same de Leva body everywhere.
    """
    if "mass_kg" in spec or "height_m" in spec:
        unknown = sorted(set(spec) - {"mass_kg", "height_m", "g"})
        if unknown or not {"mass_kg", "height_m"} <= set(spec):
            raise ValueError(
                f"body {name}: a body from anthropometry takes mass_kg and height_m (and optionally g), "
                f"got keys {sorted(spec)}"
            )
        return body_from_anthropometry(
            float(spec["mass_kg"]), float(spec["height_m"]), float(spec.get("g", 9.81)), name=name
        )
    return body_from_config(name, spec)
