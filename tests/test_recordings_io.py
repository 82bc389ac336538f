"""Tests of dipbalance.recordings_io: the text importer on raw fixtures (and the lossless Parquet copies
shipped in config/recordings/poststroke), the manifest and file-name routes, C3D through ezc3d (a file
written with known forces, moments and centre of pressure), and one clear error per bad input."""

from __future__ import annotations

import shutil
from pathlib import Path

import ezc3d
import numpy as np
import pytest
from ezc3d import ezc3d as ezc3d_swig

from dipbalance.core.errors import RecordingError
from dipbalance.recordings_io import (
    CONTROLS_LEGS,
    POSTSTROKE_LEGS,
    C3DLeg,
    LegColumns,
    Record,
    RecordEntry,
    RecordingSource,
    check_rates,
    entries_from_pattern,
    glob_files,
    read_columns,
    read_heights,
    read_manifest,
    read_record,
    write_record_parquet,
)

ROOT = Path(__file__).resolve().parents[1]
FIX = ROOT / "tests/data/recordings"
SHIPPED = ROOT / "config/recordings/poststroke"
TEXT = RecordingSource("text", POSTSTROKE_LEGS)


def _entry(path, height=1.7):
    return RecordEntry(str(path), "s", "0", height)


def test_text_fixture_parsed_and_parquet_copy_is_bit_identical():
    for name, copy in (
        ("Stroke 3.txt", "poststroke/stroke_3.parquet"),
        ("Control 4 trial 0.txt", "controls/control_4_trial_0.parquet"),
    ):
        text = read_columns(FIX / name, "text")
        back = read_columns(SHIPPED / copy, "parquet")
        assert list(text) == list(back)
        for k in text:
            assert text[k].dtype == np.float64 and np.array_equal(text[k], back[k]), k
    # the parse is Python's float() of the text (correctly rounded), row by row
    lines = (FIX / "Stroke 3.txt").read_text().splitlines()
    text = read_columns(FIX / "Stroke 3.txt", "text")
    for i in (0, 1, 700, len(lines) - 2):
        assert [float(v) for v in lines[i + 1].split("\t")] == [text[k][i] for k in text]


def test_read_record_legs_rate_and_manifest_heights():
    entries = read_manifest(SHIPPED / "poststroke.csv")
    assert len(entries) == 12 and entries[3].subject == "Stroke 3"
    heights = read_heights(SHIPPED / "heights.txt")
    assert all(e.height_m == heights[e.subject] for e in entries)
    rec = read_record(entries[3], RecordingSource("parquet", POSTSTROKE_LEGS))
    assert rec.fs == 100.0 and set(rec.legs) == {"paretic", "non-paretic"}
    fap, fz, cop = rec.legs["paretic"]
    assert np.all(fz > 0) and len(fap) == len(cop)
    controls = read_manifest(SHIPPED / "controls.csv")
    assert len(controls) == 66 and len({e.subject for e in controls}) == 22


def test_file_name_pattern(tmp_path):
    for n in ("Control 4 trial 0.txt", "Stroke 3.txt"):
        shutil.copy(FIX / n, tmp_path / n)
    heights = {"Control 4": 1.6, "Stroke 3": 1.525}
    got = entries_from_pattern(
        [tmp_path / "Control 4 trial 0.txt"],
        r"Control (?P<subject>\d+) trial (?P<trial>\d+)\.txt",
        heights,
        "Control {subject}",
    ).entries
    assert (got[0].subject, got[0].trial, got[0].height_m) == ("Control 4", "0", 1.6)
    with pytest.raises(RecordingError, match="has no height"):
        entries_from_pattern([tmp_path / "Stroke 3.txt"], r"Stroke (?P<subject>\d+)\.txt", {}, "Stroke {subject}")
    with pytest.raises(RecordingError, match=r"Stroke 3\.txt: no file name matches the pattern 'Control"):
        entries_from_pattern([tmp_path / "Stroke 3.txt"], r"Control (?P<subject>\d+)\.txt", heights)


def _write_text(path, cols, delimiter="\t"):
    names = list(cols)
    rows = np.column_stack([cols[k] for k in names])
    path.write_text(
        delimiter.join(names) + "\n" + "\n".join(delimiter.join(f"{v:.6f}" for v in r) for r in rows) + "\n"
    )


def _fixture_cols():
    return read_columns(FIX / "Stroke 3.txt", "text")


def test_comma_separated_text(tmp_path):
    cols = _fixture_cols()
    _write_text(tmp_path / "r.csv", cols, ",")
    got = read_columns(tmp_path / "r.csv", "text")
    assert all(np.array_equal(got[k], cols[k]) for k in cols)


@pytest.mark.parametrize(
    "edit,match",
    [
        (
            lambda c: c.pop("paretic CPap (m)"),
            r"bad\.txt: no column \['paretic CPap \(m\)'\] in its header \(line 1\); columns found: \['time \(s\)'",
        ),
        (
            lambda c: c["time (s)"].__setitem__(50, c["time (s)"][49]),
            r"bad\.txt: line 52: time does not increase \(0\.49 s then 0\.49 s\)",
        ),
        (
            lambda c: c["time (s)"].__setitem__(slice(100, None), c["time (s)"][100:] + 0.005),
            r"bad\.txt: line 102 \(t = 1\.005 s\): time step 0\.015 s \(from 0\.99 s\), the record's median step "
            r"0\.01 s: non-uniform time",
        ),
        (
            lambda c: c["non-paretic Fap (N)"].__setitem__(10, np.nan),
            r"bad\.txt: line 12 \(t = 0\.1 s\): non-paretic Fap \(N\) is 'nan'; finite numbers required",
        ),
        (
            lambda c: c["paretic Fvert (N)"].__setitem__(200, -1.0),
            r"bad\.txt: line 202 \(t = 2 s\): leg 'paretic' vertical force -1 N <= 0: the foot is off its plate",
        ),
    ],
)
def test_bad_text_input_one_clear_error(tmp_path, edit, match):
    cols = {k: v.copy() for k, v in _fixture_cols().items()}
    edit(cols)
    path = tmp_path / "bad.txt"
    _write_text(path, cols)
    with pytest.raises(RecordingError, match=match) as e:
        read_record(_entry(path), TEXT)
    assert str(path) in str(e.value)


def test_bad_parquet_and_height(tmp_path):
    path = tmp_path / "r.parquet"
    write_record_parquet(path, _fixture_cols(), {"source": "test"})
    assert read_record(_entry(path), RecordingSource("parquet", POSTSTROKE_LEGS)).fs == 100.0
    with pytest.raises(RecordingError, match="has height nan"):
        read_record(_entry(path, float("nan")), RecordingSource("parquet", POSTSTROKE_LEGS))
    (tmp_path / "junk.parquet").write_bytes(b"not parquet at all")
    with pytest.raises(RecordingError, match="junk.parquet: cannot be read as parquet"):
        read_record(_entry(tmp_path / "junk.parquet"), RecordingSource("parquet", POSTSTROKE_LEGS))
    with pytest.raises(RecordingError, match="no column"):
        read_record(_entry(path), RecordingSource("parquet", CONTROLS_LEGS))


def test_manifest_without_height(tmp_path):
    m = tmp_path / "m.csv"
    m.write_text("subject,trial,path,height_m\nA,0,a.txt,1.7\nB,0,b.txt,\n")
    with pytest.raises(RecordingError, match=r"m.csv: line 3 \(subject 'B'\) has height_m ''"):
        read_manifest(m)
    m.write_text("subject,trial,file\nA,0,a.txt\n")
    with pytest.raises(RecordingError, match=r"columns \['subject', 'trial', 'file'\]; required"):
        read_manifest(m)


def test_mixed_rates_named():
    a = Record(RecordEntry("a.txt", "A", "0", 1.7), 100.0, {})
    b = Record(RecordEntry("b.txt", "B", "0", 1.7), 1000.0, {})
    assert check_rates("g", [a, a]) == 100.0
    with pytest.raises(RecordingError, match=r"mixed sampling rates \(100 Hz: a.txt, a.txt; 1000 Hz: b.txt\)"):
        check_rates("g", [a, a, b])


def _c3d(path, fs, fx, fz, cop_x, cop_y, moments=None, corners=None, origin=(0.0, 0.0, 0.0), units=None):
    """A C3D file with one type-2 force platform (analog channels Fx Fy Fz Mx My Mz, about its transducer
    origin: N and N x position unit), its corners, ``ORIGIN`` and ``POINT:UNITS``."""
    n = len(fx)
    c = ezc3d.c3d()
    c["parameters"]["POINT"]["RATE"]["value"] = [fs]
    c["parameters"]["POINT"]["LABELS"]["value"] = ("m",)
    if units is not None:
        c.add_parameter("POINT", "UNITS", [units])
    c["data"]["points"] = np.ones((4, 1, n))
    c["parameters"]["ANALOG"]["RATE"]["value"] = [fs]
    c["parameters"]["ANALOG"]["LABELS"]["value"] = ("Fx", "Fy", "Fz", "Mx", "My", "Mz")
    zero = np.zeros(n)
    if moments is None:  # about the plate origin, of the force at the CoP (surface at the origin's height)
        moments = (cop_y * fz, -cop_x * fz, cop_x * zero - cop_y * fx)
    c["data"]["analogs"] = np.array([fx, zero, fz, *moments])[None]

    def add(name, value, integer=False):
        c.add_parameter("FORCE_PLATFORM", name, np.asarray(value, dtype=float))
        if integer:
            c["parameters"]["FORCE_PLATFORM"][name]["type"] = ezc3d_swig.INT

    if corners is None:
        corners = np.array([[250, 250, 0], [-250, 250, 0], [-250, -250, 0], [250, -250, 0]], float)
    add("USED", [1], True)
    add("TYPE", [2], True)
    add("ZERO", [1, 0], True)
    add("CORNERS", np.asarray(corners, float).T[..., None])
    add("ORIGIN", np.asarray(origin, float).reshape(3, 1))
    add("CHANNEL", np.arange(1, 7).reshape(6, 1), True)
    add("CAL_MATRIX", np.zeros((6, 6, 1)))
    c.write(str(path))


def test_c3d_forces_and_cop_from_moments(tmp_path):
    fs, n = 100.0, 400
    t = np.arange(n) / fs
    fx = 5 * np.cos(t)  # on the plate
    fz = -(700 + 10 * np.sin(t))
    cop_x, cop_y = 0.05 + 0.02 * np.sin(2 * t), 0.03 + 0.01 * np.cos(3 * t)
    _c3d(tmp_path / "r.c3d", fs, fx, fz, cop_x, cop_y)
    src = RecordingSource("c3d", {"left": C3DLeg(platform=1, ap_axis="x")})
    rec = read_record(_entry(tmp_path / "r.c3d"), src)
    fap, fvert, cop = rec.legs["left"]
    assert rec.fs == fs
    np.testing.assert_allclose(fap, -fx, rtol=1e-6, atol=1e-5)  # ground reaction on the foot = -force on plate
    np.testing.assert_allclose(fvert, -fz, rtol=1e-6)
    np.testing.assert_allclose(cop, cop_x, rtol=0, atol=1e-6)
    with pytest.raises(RecordingError, match="names force platform 2; the file has 1"):
        read_record(_entry(tmp_path / "r.c3d"), RecordingSource("c3d", {"left": C3DLeg(platform=2)}))


def test_unreadable_c3d(tmp_path):
    (tmp_path / "bad.c3d").write_bytes(b"\x00" * 600)
    with pytest.raises(RecordingError, match=r"bad.c3d: unreadable C3D file") as e:
        read_record(_entry(tmp_path / "bad.c3d"), RecordingSource("c3d", {"left": C3DLeg(platform=1)}))
    assert "\n" not in str(e.value)  # one line


def test_truncated_c3d_is_one_error_naming_the_file(tmp_path):
    """A valid C3D cut short (its data block gone): the same one error, naming the file."""
    fs, n = 100.0, 400
    t = np.arange(n) / fs
    _c3d(tmp_path / "ok.c3d", fs, 5 * np.cos(t), -(700 + 0 * t), 0.05 + 0 * t, 0 * t)
    data = (tmp_path / "ok.c3d").read_bytes()
    (tmp_path / "cut.c3d").write_bytes(data[: len(data) // 3])
    with pytest.raises(RecordingError, match=r"recording .*cut.c3d: unreadable C3D file") as e:
        read_record(_entry(tmp_path / "cut.c3d"), RecordingSource("c3d", {"left": C3DLeg(platform=1)}))
    assert "\n" not in str(e.value)


def test_c3d_end_to_end_known_slope_and_cop_from_moments_about_an_offset_origin(tmp_path):
    """A C3D with forces and moments only (no CoP channel) of a plate away from the lab origin, its transducer
    off the surface centre: the CoP the reader computes from forces, moments and ORIGIN is the generating one,
    and the source estimator's IP is the generating slope in every band.

    Generating signals: the foot's AP ground reaction ``Fap`` white, ``Fvert = 700 N`` plus noise, so
    ``theta_F = Fap / Fvert`` (the estimator's ``-Fx / Fz`` with ``Fx = -Fap``) and the CoP (m)
    ``cop = z_ip theta_F + 0.31``: IP height ``z_ip`` exactly. The plate's force is minus the foot's; the
    moment about the surface centre of the force at the CoP is ``P x F``, and about the transducer (at
    ``-ORIGIN`` from the centre, C3D's convention as ezc3d reads it) ``P x F + ORIGIN x F``."""
    from dipbalance.core.recordings import RecordingSettings, record_ip_ratio

    fs, n, z_ip, height = 100.0, 6000, 0.9, 1.7
    rng = np.random.default_rng(3)
    fap = rng.normal(0, 4.0, n)
    fap -= fap.mean()
    fvert = 700.0 + rng.normal(0, 3.0, n)
    cop = z_ip * fap / fvert + 0.31  # m, lab frame
    centre = np.array([300.0, 120.0, 0.0])  # mm: the plate's surface centre in the lab
    corners = centre + np.array([[250, 250, 0], [-250, 250, 0], [-250, -250, 0], [250, -250, 0]], float)
    origin = np.array([2.0, -3.0, -40.0])  # mm, transducer to surface centre
    F = np.stack([-fap, np.zeros(n), -fvert], axis=1)  # N, on the plate
    P = np.stack([1e3 * cop - centre[0], np.zeros(n), np.zeros(n)], axis=1)  # mm, from the surface centre
    M = np.cross(P, F) + np.cross(np.broadcast_to(origin, F.shape), F)  # N mm, about the transducer
    _c3d(
        tmp_path / "r.c3d",
        fs,
        F[:, 0],
        F[:, 2],
        None,
        None,
        moments=tuple(M.T),
        corners=corners,
        origin=origin,
        units="mm",
    )
    rec = read_record(
        _entry(tmp_path / "r.c3d", height), RecordingSource("c3d", {"l": C3DLeg(platform=1, ap_axis="x")})
    )
    got_fap, got_fvert, got_cop = rec.legs["l"]
    # the file holds float32 channels: forces to ~1e-7 relative, the CoP (moment / force) to ~1e-7 x 0.6 m
    np.testing.assert_allclose(got_fap, fap, rtol=0, atol=1e-5)
    np.testing.assert_allclose(got_fvert, fvert, rtol=1e-6)
    np.testing.assert_allclose(got_cop, cop, rtol=0, atol=1e-6)
    f, ratio = record_ip_ratio(got_fap, got_fvert, got_cop, rec.fs, height, RecordingSettings())
    assert len(f) == 11
    # float32 rounding of the channels (~1e-7 relative) moves each band's slope far below 1e-4
    np.testing.assert_allclose(ratio, z_ip / (0.56 * height), rtol=1e-4)


def test_source_validation():
    with pytest.raises(ValueError, match="format"):
        RecordingSource("xls", POSTSTROKE_LEGS)
    with pytest.raises(ValueError, match="C3DLeg"):
        RecordingSource("c3d", {"l": LegColumns("a", "b", "c")})


def test_glob_files_natural_order(tmp_path):
    for n in ("Control 10 trial 0.txt", "Control 2 trial 0.txt", "Control 2 trial 1.txt", "notes.md"):
        (tmp_path / n).write_text("x")
    assert [p.name for p in glob_files(tmp_path, "Control *.txt")] == [
        "Control 2 trial 0.txt",
        "Control 2 trial 1.txt",
        "Control 10 trial 0.txt",
    ]
