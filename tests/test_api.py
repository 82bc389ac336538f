"""The public API (dipbalance.api, ``import dipbalance as db``): its doctests; a synthetic CoP with a known IP
through each of the six definitions; the same numbers as the workflow's stage on the shipped fixtures; each bad
input one error naming it; the closed form against the engine's and a fit that recovers a model curve."""

from __future__ import annotations

import doctest
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import dipbalance as db
from dipbalance import api
from dipbalance.core.errors import ConfigError, RecordingError
from dipbalance.core.recordings import RecordingSettings
from dipbalance.fit.recordings import fitted_curve
from dipbalance.pipeline import recordings as stage
from dipbalance.recordings_io import POSTSTROKE_LEGS, RecordEntry, RecordingGroup, RecordingSource

ROOT = Path(__file__).resolve().parents[1]
STROKE = ROOT / "tests/data/recordings/Stroke 3.txt"
CONTROL = ROOT / "tests/data/recordings/Control 4 trial 0.txt"


def test_doctests():
    """Every example of the API's docstrings runs as written."""
    r = doctest.testmod(api, optionflags=doctest.NORMALIZE_WHITESPACE)
    assert r.attempted >= 10 and r.failed == 0


def test_import_is_cheap_and_names_are_lazy():
    """``import dipbalance`` imports neither numpy nor the API; the first use of a name does."""
    code = "import sys, dipbalance as db; a = 'numpy' in sys.modules; db.ip_curve; "
    code += "print(a, 'dipbalance.api' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    assert out == ["False", "True"]
    assert set(db._API) <= set(dir(db)) and all(getattr(db, n) is getattr(api, n) for n in db._API)
    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        db.nope  # noqa: B018


def _leg(n=6000, ip=0.9, seed=0):
    theta = 0.01 * np.random.default_rng(seed).standard_normal(n)
    return theta, {"fap": 700.0 * theta, "fvert": np.full(n, 700.0), "cop": 0.2 + ip * theta}


@pytest.mark.parametrize("method", api.METHODS)
def test_known_ip_by_each_definition(method):
    """A CoP that is ``0.9 theta_F`` plus a constant: every definition's IP is 0.9 m at every frequency (the
    matrix of [theta_F, CoP] is rank one, so every rule on it reads its slope) with a perfect fit."""
    _, leg = _leg()
    c = db.ip_curve(leg, fs=100.0, com_height=1.0, method=method)
    np.testing.assert_allclose(c.ip_m, 0.9, rtol=1e-9)
    np.testing.assert_allclose(c.ip_ratio, 0.9, rtol=1e-9)
    if method != "cpsd_sdratio":
        np.testing.assert_allclose(c.gof, 1.0, rtol=1e-9)


def test_the_sign_is_chosen_by_name():
    """``fx`` is the foot force, ``-Fap``: the same arrays named the other way give the opposite IP."""
    theta, leg = _leg()
    as_fap = db.ip_curve(leg, fs=100.0, height=1.7)
    as_fx = db.ip_curve({"fx": -leg["fap"], "fz": leg["fvert"], "cop": leg["cop"]}, fs=100.0, height=1.7)
    np.testing.assert_array_equal(as_fap.ip_ratio, as_fx.ip_ratio)
    wrong = db.ip_curve({"fx": leg["fap"], "fz": leg["fvert"], "cop": leg["cop"]}, fs=100.0, height=1.7)
    np.testing.assert_allclose(wrong.ip_ratio, -as_fap.ip_ratio, rtol=1e-12)


def test_same_numbers_as_the_workflow_stage(tmp_path):
    """ip_curve on the shipped raw text fixture equals the workflow's stage (group_ip_trials) bit for bit."""
    source = RecordingSource("text", POSTSTROKE_LEGS)
    group = RecordingGroup(
        "g", "", source, ("paretic", "non-paretic"), "error", (RecordEntry(str(STROKE), "s3", "0", 1.525),)
    )
    df = stage.group_ip_trials(group, RecordingSettings(), tmp_path / "ip.parquet")
    rec = db.read_recording(STROKE, legs=["paretic", "non-paretic"], height=1.525)
    c = db.ip_curve(rec)
    t = c.table()
    assert list(t.columns) == api.TABLE_COLUMNS
    merged = t.merge(df, on=["leg", "f_hz"], suffixes=("", "_wf"))
    assert len(merged) == len(df) == 2 * 11
    np.testing.assert_array_equal(merged["ip_ratio"], merged["ip_ratio_wf"])
    np.testing.assert_array_equal(merged["gof"], merged["gof_wf"])
    np.testing.assert_array_equal(merged["excluded"], merged["excluded_wf"])
    np.testing.assert_allclose(t["ip_m"], t["ip_ratio"] * 0.56 * 1.525, rtol=1e-15)


def test_group_curve_is_the_mean_and_sd_of_the_kept_records():
    rec = db.read_recording(CONTROL, legs=["dominant", "non-dominant"], height=1.6)
    c = db.ip_curve([rec, db.read_recording(STROKE, legs=["paretic", "non-paretic"], height=1.525)])
    assert c.record_ip_ratio.shape == (4, 11) and c.leg == ("dominant", "non-dominant", "non-paretic", "paretic")
    kept = np.where(c.excluded, np.nan, c.record_ip_ratio)
    np.testing.assert_allclose(c.ip_ratio, np.nanmean(kept, axis=0), rtol=1e-14)
    np.testing.assert_allclose(c.sd, np.nanstd(kept, axis=0, ddof=1), rtol=1e-12)
    np.testing.assert_array_equal(c.n, (~c.excluded).sum(axis=0))
    s = db.ip_curve(rec, legs="sum")
    assert s.leg == ("sum",)


@pytest.mark.parametrize(
    "edit, error, match",
    [
        (lambda leg: leg | {"cop": 100 * leg["cop"]}, RecordingError, r"not a CoP in metres .*: a CoP in cm\?"),
        (lambda leg: leg | {"cop": 1000 * leg["cop"]}, RecordingError, r"a CoP in mm\?"),
        (
            lambda leg: leg | {"cop": np.where(np.arange(6000) == 17, np.nan, leg["cop"])},
            RecordingError,
            r"sample 17: cop is nan",
        ),
        (
            lambda leg: leg | {"fvert": np.where(np.arange(6000) == 3, np.inf, leg["fvert"])},
            RecordingError,
            "sample 3: fvert is inf",
        ),
        (lambda leg: leg | {"cop": leg["cop"][:-1]}, RecordingError, r"shapes \[\(6000,\), \(6000,\), \(5999,\)\]"),
        (lambda leg: {"fvert": leg["fvert"], "cop": leg["cop"]}, ConfigError, r"exactly one of \['fap', 'fx'\]"),
        (lambda leg: leg | {"fx": -leg["fap"]}, ConfigError, r"exactly one of \['fap', 'fx'\]"),
        (lambda leg: leg | {"copx": leg["cop"]}, ConfigError, r"no signal \['copx'\]"),
        (lambda leg: {k: v[:300] for k, v in leg.items()}, RecordingError, r"arrays\[0\], leg 'leg': 300 samples"),
    ],
)
def test_bad_arrays_one_clear_error(edit, error, match):
    _, leg = _leg()
    with pytest.raises(error, match=match):
        db.ip_curve(edit(leg), fs=100.0, height=1.7)


@pytest.mark.parametrize(
    "kwargs, error, match",
    [
        (dict(height=170.0), RecordingError, r"height 170, which is not a height in metres .*: a height in cm\?"),
        (dict(com_height=95.0), RecordingError, r"com_height 95, which is not a CoM height in metres .*in cm\?"),
        (dict(height=1.7, com_height=0.95), ConfigError, "not both"),
        (dict(), RecordingError, "no height"),
        (dict(height=1.7, fs=0.0), ConfigError, "fs 0.0"),
        (dict(height=1.7, method="zip"), ConfigError, r"method: 'zip' is not one of \['cpsd_gain'"),
        (dict(height=1.7, window="hann"), ConfigError, r"no setting \['window'\]; settings: \['bands'"),
        (dict(height=1.7, detrend="cubic"), ConfigError, r"recordings.detrend: 'cubic'"),
    ],
)
def test_bad_arguments_one_clear_error(kwargs, error, match):
    _, leg = _leg()
    kwargs = {"fs": 100.0} | kwargs
    with pytest.raises(error, match=match):
        db.ip_curve(leg, **kwargs)


def test_settings_are_the_recordings_estimators():
    _, leg = _leg()
    c = db.ip_curve(leg, fs=100.0, height=1.7, bands={"f_min": 2.0, "f_max": 4.0}, trim_fraction=0.1)
    np.testing.assert_array_equal(c.f_hz, [2.0, 2.5, 3.0, 3.5, 4.0])


def test_a_file_with_a_cop_in_cm_is_named(tmp_path):
    """The same check in the workflow's reader: a CoP column in cm is one error naming the file and column."""
    lines = STROKE.read_text().splitlines()
    head, rows = lines[0], [r.split("\t") for r in lines[1:]]
    for r in rows:
        r[3] = f"{100 * float(r[3]):.4f}"
    bad = tmp_path / "cm.txt"
    bad.write_text("\n".join([head, *("\t".join(r) for r in rows)]) + "\n")
    with pytest.raises(RecordingError, match=r"cm.txt: leg 'paretic' CoP paretic CPap \(m\) spans .* a CoP in cm\?"):
        db.read_recording(bad, legs=["paretic", "non-paretic"], height=1.5)


def test_read_recording_columns_and_errors(tmp_path):
    cols = {"a": {"fap": "paretic Fap (N)", "fvert": "paretic Fvert (N)", "cop": "paretic CPap (m)"}}
    rec = db.read_recording(STROKE, columns=cols)
    assert list(rec.legs) == ["a"] and rec.fs == 100.0
    with pytest.raises(ConfigError, match="each leg needs a mapping with"):
        db.read_recording(STROKE, columns={"a": {"fx": "x"}})
    with pytest.raises(RecordingError, match=r"no column \['left Fap \(N\)'"):
        db.read_recording(STROKE)
    with pytest.raises(ConfigError, match="recordings format 'csv'"):
        db.read_recording(STROKE, format="csv")


def test_predict_ip_against_the_engine_and_zero_delay():
    """predict_ip is the recordings fit's closed form (fitted_curve at the data's frequencies), and a zero
    feedback delay changes nothing (DelayedLQR at zero delay is LQR; its per-design Riccati solver and the fits'
    batch solver give curves within 1e-5 of each other, tests/test_engine.py)."""
    body = db.body_from_mass_height(80.0, 1.8)
    f, r = db.predict_ip(body, 1e6, 0.7, 1.2, omega=0.3)
    ref = fitted_curve("g", {"beta": 0.7, "sigma_r": 1.2, "omega": 0.3}, f, body, 1e6)
    np.testing.assert_allclose(r, ref[ref["at_data"]]["ip_ratio"], rtol=1e-12)
    _, r0 = db.predict_ip(body, 1e6, 0.7, 1.2)
    _, rd = db.predict_ip(body, 1e6, 0.7, 1.2, delay=0.0)
    np.testing.assert_allclose(rd, r0, rtol=1e-5)
    _, late = db.predict_ip(body, 1e6, 0.7, 1.2, delay=0.05)
    assert np.max(np.abs(late - r0)) > 1e-3
    with pytest.raises(ConfigError, match="no stabilising LQR"):
        db.predict_ip(body, 1e6, 0.7, 1.2, omega=1.0)
    with pytest.raises(ConfigError, match="is not a height in metres"):
        db.body_from_mass_height(80.0, 180.0)


def test_fit_recovers_a_model_curve():
    """Three parameters: the model's own curve at a grid point is fitted back to it with RMSE ~ 0."""
    body = db.body_from_mass_height(70.0, 1.75)
    f, ratio = db.predict_ip(body, 1e6, 0.5, 1.5, omega=0.2)
    z = np.zeros((1, len(f)), bool)
    curve = db.IPCurve(
        f,
        ratio,
        0 * f,
        np.ones(len(f), int),
        ratio[None],
        ratio[None],
        z,
        z,
        ("m",),
        ("m",),
        ("sum",),
        np.array([body.com_height]),
        "bpf_geom",
    )
    fit = db.fit_ip_curve(curve, body)
    assert (fit["beta_grid"], fit["sigma_r_grid"], fit["omega_grid"]) == (0.5, 1.5, 0.2)
    assert fit["rmse"] < 1e-6
    with pytest.raises(ConfigError, match="parameters 4"):
        db.fit_ip_curve(curve, body, parameters=4)
