"""What the console knows of a running workflow, from Snakemake's log events: the jobs planned per rule, those
running and done, how long each rule's jobs take, and from that the time left and the progress line."""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field

from snakemake.logging import format_percentage

__all__ = ["Job", "Run", "clock", "duration"]

#: A plain progress line (stderr not a terminal) at every this many percent of the jobs, and when a rule starts.
PLAIN_STEP = 5


@dataclass
class Job:
    """A job as its ``job_info`` event names it, and when it started (``time.monotonic``)."""

    rule: str
    wildcards: dict
    log: list
    started: float


def clock(seconds: float) -> str:
    """``1:02:05``: a time span as hours, minutes and seconds (as Snakemake's ``Elapsed time``)."""
    s = int(seconds)
    return f"{s // 3600}:{s // 60 % 60:02d}:{s % 60:02d}"


def duration(seconds: float) -> str:
    """``40 s``, ``12 min``, ``1 h 05 min``: a time left, to the unit that matters."""
    if seconds < 60:
        return f"{max(1, round(seconds))} s"
    minutes = round(seconds / 60)
    return f"{minutes} min" if minutes < 60 else f"{minutes // 60} h {minutes % 60:02d} min"


@dataclass
class Run:
    """A run's jobs, fed by the handler's events; ``now`` is ``time.monotonic()`` throughout."""

    start: float
    planned: dict = field(default_factory=dict)  # rule -> jobs planned (the run_info table, its order)
    total: int = 0
    done: int = 0
    jobs: dict = field(default_factory=dict)  # jobid -> Job, every job started
    running: dict = field(default_factory=dict)  # jobid -> Job
    spent: Counter = field(default_factory=Counter)  # rule -> seconds its finished jobs took
    finished: Counter = field(default_factory=Counter)  # rule -> its finished jobs
    failed: list = field(default_factory=list)  # Job, in the order they failed
    _bucket: int = 0
    _stages: set = field(default_factory=set)

    def plan(self, stats: dict, now: float) -> None:
        """The ``run_info`` event's table (rule -> jobs, and ``total``): the run's jobs; its clock starts."""
        self.planned = {r: int(n) for r, n in stats.items() if r != "total"}
        self.total, self.start = int(stats.get("total", sum(self.planned.values()))), now

    def started(self, jobid: int, job: Job) -> None:
        self.jobs[jobid] = self.running[jobid] = job

    def ended(self, jobid: int, now: float, ok: bool = True) -> Job | None:
        """A job finished (``ok``) or failed; the job, if it was seen starting."""
        job = self.running.pop(jobid, None) or self.jobs.get(jobid)
        if job is not None and ok:
            self.spent[job.rule] += now - job.started
            self.finished[job.rule] += 1
        elif job is not None:
            self.failed.append(job)
        return job

    def left(self, now: float) -> float | None:
        """Seconds until the last job ends; None while most of the jobs to do belong to rules none of whose jobs
        has finished (their cost is not known yet: the first jobs of a study, fits, can take far longer than the
        many trials after them).

        Each rule's jobs still to do cost the mean time of its finished jobs (of all finished jobs for a rule
        none of whose jobs has finished), less what its running jobs have already spent; job time turns into
        wall time at the rate the run has had so far (wall time over the job time spent), which holds the
        parallelism of ``--cores``."""
        n = sum(self.finished.values())
        to_do = {r: max(k - self.finished[r], 0) for r, k in self.planned.items()}
        unknown = sum(k for r, k in to_do.items() if not self.finished[r])
        if not n or 2 * unknown > sum(to_do.values()):
            return None
        mean_all = sum(self.spent.values()) / n
        mean = {r: self.spent[r] / self.finished[r] if self.finished[r] else mean_all for r in self.planned}
        todo = sum(k * mean[r] for r, k in to_do.items())
        in_flight = [(now - j.started, mean.get(j.rule, mean_all)) for j in self.running.values()]
        todo -= sum(min(spent, m) for spent, m in in_flight)
        job_time = sum(self.spent.values()) + sum(spent for spent, _ in in_flight)
        return max(todo, 0.0) * (now - self.start) / job_time if job_time > 0 else None

    def line(self, now: float) -> str:
        """``12 of 40 steps (30%) done · running simulate ×2 · 0:00:14 elapsed · about 30 s left``."""
        share = format_percentage(self.done, self.total) if self.total else "0%"
        parts = [f"{self.done} of {self.total} steps ({share}) done"]
        rules = Counter(j.rule for j in self.running.values())
        if rules:
            order = [r for r in self.planned if r in rules] + [r for r in rules if r not in self.planned]
            parts.append("running " + ", ".join(r + (f" ×{rules[r]}" if rules[r] > 1 else "") for r in order))
        if self.failed:
            parts.append(f"{len(self.failed)} failed")
        parts.append(f"{clock(now - self.start)} elapsed")
        if self.done < self.total:
            left = self.left(now)
            parts.append("estimating the time left" if left is None else f"about {duration(left)} left")
        return " · ".join(parts)

    def milestone(self) -> bool:
        """Whether a plain line is due: the jobs done have passed another :data:`PLAIN_STEP` percent, or a rule
        has started its first job, since the last call that said so."""
        bucket = self.done * 100 // (PLAIN_STEP * self.total) if self.total else 0
        stages = {j.rule for j in self.running.values()} - self._stages
        due = bucket > self._bucket or bool(stages)
        self._bucket, self._stages = max(bucket, self._bucket), self._stages | stages
        return due
