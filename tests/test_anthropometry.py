"""Tests of dipbalance.core.anthropometry: de Leva (1996) bodies against the published lumped bodies
(the post-stroke groups' ``config/recordings/poststroke/groups.json``, the dos Santos groups in
``config/config.yaml``) and the paper's Table 1."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml

from dipbalance.core.anthropometry import DE_LEVA_MALE, body_from_anthropometry

ROOT = Path(__file__).resolve().parents[1]
KEYS = ("m1", "m2", "l1", "l2", "c1", "c2", "j1", "j2")


def _poststroke():
    groups = json.loads((ROOT / "config/recordings/poststroke/groups.json").read_text())
    return [(k, v["mean_mass_kg"], v["mean_height_m"], v) for k, v in groups.items() if not k.startswith("_")]


def _dossantos():
    cfg = yaml.safe_load((ROOT / "config/config.yaml").read_text())
    # mean mass and height of the dos Santos groups (config/human/dossantos2017_*.csv headers)
    return [
        ("young", 62.6, 1.68, cfg["body_models"]["dossantos2017_young"]),
        ("old", 63.1, 1.57, cfg["body_models"]["dossantos2017_old"]),
    ]


@pytest.mark.parametrize("name,mass,height,ref", _poststroke() + _dossantos())
def test_published_group_bodies_reproduced(name, mass, height, ref):
    body = body_from_anthropometry(mass, height)
    for k in KEYS:
        assert getattr(body, k) == pytest.approx(ref[k], rel=1e-9), (name, k)


def test_table1_is_the_lumping_at_71_13_kg():
    """Table 1 rounds from this lumping at 1.75 m and 71.13 kg (every printed digit); at 71 kg, the
    paper's stated mass, masses and inertias are 0.16-0.19 % below Table 1 and lengths still round to it."""
    table1 = dict(m1=26.30, m2=42.88, l1=0.867, l2=0.851, c1=0.589, c2=0.332, j1=1.400, j2=2.227)
    digits = dict(m1=2, m2=2, l1=3, l2=3, c1=3, c2=3, j1=3, j2=3)
    at = body_from_anthropometry(71.13, 1.75)
    for k, v in table1.items():
        assert round(getattr(at, k), digits[k]) == v, k
    at71 = body_from_anthropometry(71.0, 1.75)
    for k in ("m1", "m2", "j1", "j2"):
        assert -2e-3 < getattr(at71, k) / table1[k] - 1 < -1.5e-3, k
    for k in ("l1", "l2", "c1", "c2"):
        assert round(getattr(at71, k), 3) == table1[k], k


def test_scaling_laws():
    """Masses scale with mass, lengths with height, inertias with mass x height^2 (independent of the tables)."""
    a = body_from_anthropometry(70.0, 1.70)
    b = body_from_anthropometry(2 * 70.0, 3 * 1.70)
    for k, s in dict(m1=2, m2=2, l1=3, l2=3, c1=3, c2=3, j1=18, j2=18).items():
        assert getattr(b, k) == pytest.approx(s * getattr(a, k), rel=1e-12), k


def test_mass_without_feet_and_com_inside_links():
    b = body_from_anthropometry(80.0, 1.80)
    seg = DE_LEVA_MALE
    feet = 2 * 0.0137  # de Leva foot
    total = sum(s.mass_fraction * (1 if k in ("head", "trunk") else 2) for k, s in seg.items())
    assert total == pytest.approx(1 - feet, abs=1e-12)
    assert b.m1 + b.m2 == pytest.approx(80.0 * (1 - feet), rel=1e-12)
    assert 0 < b.c1 < b.l1 and 0 < b.c2 < b.l2


def test_rejects_nonpositive():
    with pytest.raises(ValueError, match="mass_kg"):
        body_from_anthropometry(0.0, 1.7)
