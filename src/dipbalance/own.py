"""``python -m dipbalance ip``: the IP curves of a folder of one's own force-plate recordings, without Snakemake.

Each file is read and checked as the workflow reads a record (:func:`dipbalance.api.read_recording`) and
estimated as the workflow's rule ``recording_ip`` estimates it (:func:`dipbalance.api.ip_curve`); a file that
cannot be analysed is left out and listed with the reason (``on_bad_record: skip``), the others form the group
(:meth:`dipbalance.api.IPCurve.combine`), optionally fitted by the recordings' controller fit
(:func:`dipbalance.api.fit_ip_curve`). Outputs in one folder: ``records.csv``/``.parquet`` (:data:`RECORD_COLUMNS`),
``curve.csv``/``.parquet`` (the mean ± SD after the 3-SD exclusion), ``skipped.csv``, ``curve.png``/``.pdf``
and, with a fit, ``fit.csv``.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import pandas as pd

from .api import TABLE_COLUMNS, IPCurve, body_from_mass_height, fit_ip_curve, ip_curve, predict_ip, read_recording
from .core.errors import ConfigError, RecordingError
from .core.recordings import RecordingSettings
from .fit.recordings import SOURCE_ALPHA
from .io import write_table
from .plots.recordings import plot_ip_curve
from .plots.style import save_figure
from .recordings_io import Heights, Record, check_rates, glob_files, natural_key

__all__ = ["SUFFIXES", "RECORD_COLUMNS", "ReadOptions", "files_of", "height_of", "run_ip"]

#: The file names a folder's recordings of each format end in.
SUFFIXES = {"text": ("*.txt", "*.tsv", "*.csv"), "parquet": ("*.parquet",), "c3d": ("*.c3d",)}
#: Columns of ``records.csv``: one row per leg-record and frequency (:meth:`~dipbalance.api.IPCurve.table`).
RECORD_COLUMNS = TABLE_COLUMNS


@dataclass(frozen=True)
class ReadOptions:
    """How the command reads and estimates each file: :func:`~dipbalance.api.read_recording`'s ``format``,
    ``legs``, ``columns`` and ``time``, the subjects' heights (one ``height`` for all, or a :class:`Heights` file
    by record name), the definition ``method``, and the fit (``fit``: 0 none, 2 or 3 parameters; the group's
    body of mean height and ``mass_kg``)."""

    format: str = "text"
    legs: tuple = ("left", "right")
    columns: Mapping | None = None
    time: str = "time (s)"
    height: float | None = None
    heights: Heights | None = field(default=None, compare=False)
    method: str = "bpf_geom"
    fit: int = 0
    mass_kg: float | None = None


def files_of(paths: Sequence, fmt: str, skip=()) -> list[Path]:
    """The files named by ``paths``: each file itself, each folder's files of the format (:data:`SUFFIXES`), in
    natural order, without those of ``skip`` (a heights file in the folder)."""
    out = []
    for p in map(Path, paths):
        if p.is_dir():
            found = sorted({f for g in SUFFIXES[fmt] for f in glob_files(p, g)}, key=lambda f: natural_key(f.name))
            out += [f for f in found if f.resolve() not in {Path(s).resolve() for s in skip}]
        else:
            out.append(p)
    if not out:
        raise ConfigError(f"recordings {[str(p) for p in paths]}: no {fmt} file ({', '.join(SUFFIXES[fmt])})")
    return out


def height_of(path: Path, heights: Heights) -> tuple[str, float]:
    """``(subject, height)`` of a file from a heights file: the label that is its name without the suffix, or
    else the longest label that begins it followed by a space or ``_`` (``Control 4`` for ``Control 4 trial 0``)."""
    stem = path.stem
    found = [k for k in heights if stem == k or (stem.startswith(k) and stem[len(k)] in " _-")]
    if not found:
        raise RecordingError(f"recording {path}: no height in heights {heights.path} (labels: its name or a prefix)")
    label = max(found, key=len)
    return label, float(heights[label])


def _one(path: Path, options: ReadOptions) -> tuple[Record, IPCurve]:
    subject, height = (path.stem, options.height) if options.heights is None else height_of(path, options.heights)
    rec = read_recording(path, options.format, options.legs, options.columns, options.time, height)
    rec = replace(rec, entry=replace(rec.entry, subject=subject))
    return rec, ip_curve(rec, method=options.method)


def _fit(curve: IPCurve, options: ReadOptions, out: Path) -> pd.DataFrame:
    factor = RecordingSettings().com_height_factor  # the API's CoM height of a subject's height
    body = body_from_mass_height(options.mass_kg, float(np.mean(curve.com_height)) / factor, factor)
    row = fit_ip_curve(curve, body, parameters=options.fit)
    write_table(pd.DataFrame([row]), out / "fit.csv")
    f = np.linspace(curve.f_hz.min(), curve.f_hz.max(), 200)
    f, ratio = predict_ip(body, SOURCE_ALPHA, row["beta"], row["sigma_r"], row["omega"], None, f, curve.method)
    model = pd.DataFrame({"f_hz": f, "ip_ratio": ratio})
    model.attrs["label"] = f"fit β {row['beta']:.2g}, $σ_r$ {row['sigma_r']:.2g}, ω {row['omega']:.2g}"
    return model


def run_ip(files: Sequence[Path], options: ReadOptions, out, progress: Callable | None = None) -> dict:
    """Read, check and estimate each of ``files`` (a bad one left out with its reason, named to ``progress`` as
    ``progress(k, n, path, error)``), write the tables, the figure and the fit to the folder ``out``; returns
    ``{"written": [paths], "skipped": [(path, reason)], "curve": IPCurve}``. Every file bad, or files of mixed
    sampling rates (the workflow's rule for a group), is an error."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    records, curves, skipped = [], [], []
    for k, path in enumerate(files):
        try:
            rec, curve = _one(Path(path), options)
            records.append(rec)
            curves.append(curve)
            error = None
        except RecordingError as e:
            error = str(e)
            skipped.append((str(path), error))
        if progress is not None:
            progress(k + 1, len(files), path, error)
    write_table(pd.DataFrame(skipped, columns=["path", "reason"]), out / "skipped.csv")
    if not curves:
        raise RecordingError(f"recordings: every file is bad ({len(skipped)}; reasons in {out / 'skipped.csv'})")
    check_rates("ip", records)  # one rate, as the workflow requires of a group
    curve = IPCurve.combine(curves)
    written = [out / n for n in ("records.csv", "records.parquet", "curve.csv", "curve.parquet", "skipped.csv")]
    for p, table in zip(written[:4], (curve.table(),) * 2 + (curve.summary(),) * 2):
        write_table(table, p)
    model = _fit(curve, options, out) if options.fit else None
    figures = [out / "curve.png", out / "curve.pdf"]
    save_figure(
        plot_ip_curve(curve.table(), curve.summary(), model, f"{curve.method}: {len(curves)} of {len(files)} files"),
        figures,
    )
    written += figures + ([out / "fit.csv"] if options.fit else [])
    return {"written": written, "skipped": skipped, "curve": curve}
