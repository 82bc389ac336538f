"""Tests of dipbalance.pipeline.scheduler and .workarounds: the SIGTERM workaround's handler, that
it stops on a Snakemake it was not written for instead of leaving a silent no-op, and the switch
make bench uses (the workaround itself is tested on real runs in test_robustness.py)."""

from __future__ import annotations

import inspect
import signal
import threading
import types

import pytest
from snakemake import __version__ as SNAKEMAKE_VERSION
from snakemake.scheduling.job_scheduler import JobScheduler

from dipbalance.core.errors import ConfigError
from dipbalance.pipeline.scheduler import graceful_sigterm, install
from dipbalance.pipeline.workarounds import WRITTEN_FOR, check_snakemake


def test_the_lock_installs_the_snakemake_the_patches_were_written_for():
    assert SNAKEMAKE_VERSION == WRITTEN_FOR


def test_the_workaround_needs_the_installed_snakemakes_names():
    """The installed Snakemake's handler takes the scheduler lock (the deadlock the workaround
    avoids); a scheduler without the method stops the workflow, naming the workaround."""
    assert "with self._lock" in inspect.getsource(JobScheduler.exit_gracefully)
    bare = types.SimpleNamespace()
    with pytest.raises(ConfigError, match="workaround sigterm: .*exit_gracefully.*9.27.1"):
        install(bare)


def test_switched_off_workarounds_are_not_installed(monkeypatch):
    """DIPBALANCE_WITHOUT leaves a workaround out (make bench's side-by-side runs); an unknown name is an
    error naming the variable, the value and the allowed names."""
    old = signal.getsignal(signal.SIGTERM)
    monkeypatch.setenv("DIPBALANCE_WITHOUT", "sigterm")
    assert install(types.SimpleNamespace(exit_gracefully=lambda: None)) == []
    assert signal.getsignal(signal.SIGTERM) is old
    monkeypatch.setenv("DIPBALANCE_WITHOUT", "sigtrem")
    with pytest.raises(ConfigError, match="DIPBALANCE_WITHOUT='sigtrem'.*allowed: sigterm, forkserver"):
        install(types.SimpleNamespace(exit_gracefully=lambda: None))


def test_other_snakemake_versions_are_refused(monkeypatch):
    """The patch stops the workflow on a Snakemake it was not written for, unless switched off."""
    check_snakemake(WRITTEN_FOR)
    with pytest.raises(ConfigError, match=r"Snakemake 9\.28\.0 is installed.*9\.27\.1.*DIPBALANCE_WITHOUT=sigterm"):
        check_snakemake("9.28.0")
    monkeypatch.setenv("DIPBALANCE_WITHOUT", "sigterm")
    check_snakemake("9.28.0")


def test_sigterm_handler_stops_from_another_thread():
    called = threading.Event()
    s = types.SimpleNamespace(exit_gracefully=lambda: called.set() if threading.current_thread().daemon else None)
    old = signal.getsignal(signal.SIGTERM)
    try:
        graceful_sigterm(s)
        signal.getsignal(signal.SIGTERM)(signal.SIGTERM, None)
        assert called.wait(2.0)
    finally:
        signal.signal(signal.SIGTERM, old)
