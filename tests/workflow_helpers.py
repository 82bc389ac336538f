"""Running the real workflow on a copy of the project in a temporary directory."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import yaml

import dipbalance

ROOT = Path(__file__).resolve().parents[1]
TINY = ROOT / "config" / "test" / "tiny.yaml"
# a copy of the installed library taken with the workflow (see copy_project)
LIB = ".lib"


def copy_project(dest: Path) -> Path:
    """Copy the Snakefile, config, workflow (with its machinery, workflow/engine) and profiles into ``dest``,
    and a snapshot of the installed library into ``dest/.lib``, which every run in ``dest`` imports (:func:`env`).

    The snapshot keeps the library and the rules of one copy consistent while the sources are being
    edited: the rules name library files in their ``code`` params, and the warm workers import the library
    once per run.
    """
    dest.mkdir(parents=True, exist_ok=True)
    shutil.copy(ROOT / "Snakefile", dest / "Snakefile")
    for d in ("config", "workflow", "profiles"):
        shutil.copytree(ROOT / d, dest / d, dirs_exist_ok=True)
    shutil.copytree(
        Path(dipbalance.__file__).parent,
        dest / LIB / "dipbalance",
        dirs_exist_ok=True,
        ignore=shutil.ignore_patterns("__pycache__"),
    )
    return dest


def env(workdir: Path | None = None) -> dict:
    """This interpreter's environment; with ``workdir`` (a :func:`copy_project` copy), its library first."""
    e = dict(os.environ)
    e["PATH"] = str(Path(sys.executable).parent) + os.pathsep + e.get("PATH", "")
    e.setdefault("MPLBACKEND", "Agg")
    if workdir is not None and (Path(workdir) / LIB).is_dir():
        # the copy's library and its workflow machinery (workflow/engine) before the installed ones
        libs = [str((Path(workdir) / p).resolve()) for p in (LIB, "workflow/engine")]
        e["PYTHONPATH"] = os.pathsep.join([*libs, *([e["PYTHONPATH"]] if e.get("PYTHONPATH") else [])])
    return e


def snakemake(
    workdir: Path, *args: str, check: bool = True, timeout: float = 600, env_extra: dict | None = None
) -> subprocess.CompletedProcess:
    """Run ``snakemake ARGS`` in ``workdir`` with this interpreter's environment (and ``env_extra``)."""
    cmd = [sys.executable, "-m", "snakemake", *args]
    e = {**env(workdir), **(env_extra or {})}
    r = subprocess.run(cmd, cwd=workdir, env=e, capture_output=True, text=True, timeout=timeout)
    if check and r.returncode != 0:
        raise AssertionError(f"{' '.join(cmd)} failed ({r.returncode}):\n{r.stdout[-4000:]}\n{r.stderr[-6000:]}")
    return r


def write_config(workdir: Path, cfg: dict, name: str = "study.yaml") -> Path:
    p = workdir / name
    p.write_text(yaml.safe_dump(cfg, sort_keys=False))
    return p


def load_tiny() -> dict:
    return yaml.safe_load(TINY.read_text())


def job_counts(text: str) -> dict[str, int]:
    """Job counts per rule from Snakemake's "Job stats" table ({} if there is nothing to do)."""
    counts: dict[str, int] = {}
    if "Nothing to be done" in text:
        return counts
    block = text.split("Job stats:", 1)[1]
    for line in block.splitlines()[3:]:
        m = re.match(r"^(\w+)\s+(\d+)$", line.strip())
        if not m:
            break
        if m.group(1) != "total":
            counts[m.group(1)] = int(m.group(2))
    return counts


def planned_outputs(text: str) -> list[str]:
    """The outputs of the jobs listed in a Snakemake log or dry run."""
    return re.findall(r"^\s+output: (.+)$", text, flags=re.M)


def dry_run_jobs(workdir: Path, configfile: Path | None = None, *args: str) -> tuple[dict[str, int], list[str]]:
    """Job counts per rule and the outputs of the jobs a dry run would execute."""
    conf = ("--configfile", str(configfile)) if configfile is not None else ()
    r = snakemake(workdir, *conf, "-n", "--cores", "1", *args)
    text = r.stdout + r.stderr
    return job_counts(text), planned_outputs(text)
