"""Running the real workflow on a copy of the project in a temporary directory."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]
TINY = ROOT / "config" / "test" / "tiny.yaml"


def copy_project(dest: Path) -> Path:
    """Copy the Snakefile, config and workflow into ``dest`` (the library is the installed one)."""
    dest.mkdir(parents=True, exist_ok=True)
    shutil.copy(ROOT / "Snakefile", dest / "Snakefile")
    for d in ("config", "workflow", "profiles"):
        shutil.copytree(ROOT / d, dest / d, dirs_exist_ok=True)
    return dest


def env() -> dict:
    e = dict(os.environ)
    e["PATH"] = str(Path(sys.executable).parent) + os.pathsep + e.get("PATH", "")
    e.setdefault("MPLBACKEND", "Agg")
    return e


def snakemake(workdir: Path, *args: str, check: bool = True, timeout: float = 600) -> subprocess.CompletedProcess:
    """Run ``snakemake ARGS`` in ``workdir`` with this interpreter's environment."""
    cmd = [sys.executable, "-m", "snakemake", *args]
    r = subprocess.run(cmd, cwd=workdir, env=env(), capture_output=True, text=True, timeout=timeout)
    if check and r.returncode != 0:
        raise AssertionError(f"{' '.join(cmd)} failed ({r.returncode}):\n{r.stdout[-4000:]}\n{r.stderr[-6000:]}")
    return r


def write_config(workdir: Path, cfg: dict, name: str = "study.yaml") -> Path:
    p = workdir / name
    p.write_text(yaml.safe_dump(cfg, sort_keys=False))
    return p


def load_tiny() -> dict:
    return yaml.safe_load(TINY.read_text())


def dry_run_jobs(workdir: Path, configfile: Path) -> tuple[dict[str, int], list[str]]:
    """Job counts per rule and the outputs of the jobs a dry run would execute."""
    r = snakemake(workdir, "--configfile", str(configfile), "-n", "--cores", "1")
    text = r.stdout + r.stderr
    counts: dict[str, int] = {}
    if "Nothing to be done" not in text:
        block = text.split("Job stats:", 1)[1]
        for line in block.splitlines()[3:]:
            m = re.match(r"^(\w+)\s+(\d+)$", line.strip())
            if not m:
                break
            if m.group(1) != "total":
                counts[m.group(1)] = int(m.group(2))
    outputs = re.findall(r"^\s+output: (.+)$", text, flags=re.M)
    return counts, outputs
