"""Running a manifest: each configuration fitted and designed through :func:`auvid.fit` and
:func:`auvid.design`, in its own process (or on a Dask cluster). One that fails comes back
with its one-line error and never stops the others; results come back in manifest order,
whatever the parallelism."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from auvid.batch.gates import GateResult, evaluate_gates
from auvid.config.manifest import Job, Manifest
from auvid.errors import AuvidError
from auvid.pipeline import Design, FitRun
from auvid.threads import one_thread

__all__ = ["JobResult", "run_job", "run_batch"]


@dataclass(frozen=True, eq=False)
class JobResult:
    """One configuration's outcome: the fit and design when it ran, else its error."""

    name: str
    ok: bool
    error: str | None
    seconds: float
    run: FitRun | None = None
    design: Design | None = None
    flown: str | None = None
    gates: tuple[GateResult, ...] = ()

    @property
    def gates_passed(self) -> bool | None:
        return all(g.passed for g in self.gates) if self.ok else None

    def to_dict(self) -> dict[str, Any]:
        """The configuration's entry in summary.json (without its reports)."""
        out: dict[str, Any] = {"name": self.name, "ok": self.ok, "error": self.error}
        if self.ok:
            out["flown"] = self.flown
        out["gates"] = [g.to_dict() for g in self.gates]
        out["gates_passed"] = self.gates_passed
        out["seconds"] = self.seconds
        return out


@one_thread
def run_job(job: Job) -> JobResult:
    """Fit and design one configuration; never raises: failures come back as an error line.
    One BLAS thread: workers x threads stay within the cores, whatever the executor."""
    from auvid.config import load_log_config
    from auvid.pipeline import design, fit

    t0 = time.perf_counter()
    try:
        cfg = load_log_config(job.config) if job.config else None
        run = fit(list(job.logs), cfg)
        d = design(run, settings=job.design)
        flown, gates = evaluate_gates(d, job.gates)
        return JobResult(
            job.name, True, None, time.perf_counter() - t0, run, d, flown, tuple(gates)
        )
    except AuvidError as e:
        msg = " ".join(str(e).split())
    except Exception as e:  # a bug must not stop the other configurations either
        msg = f"internal error ({type(e).__name__}: {e}); please report it"
    return JobResult(job.name, False, msg, time.perf_counter() - t0)


def run_batch(
    manifest: Manifest,
    jobs: int | None = None,
    executor: str = "process",
    scheduler: str | None = None,
    on_start: Callable[[str], None] | None = None,
    on_done: Callable[[JobResult], None] | None = None,
) -> list[JobResult]:
    """Run every configuration of ``manifest``; results in manifest order.

    ``executor``: "process" (this machine, ``jobs`` processes, default the number of cores)
    or "dask" (``scheduler`` address, or a local cluster).
    """
    import os

    n = jobs or os.cpu_count() or 1
    todo = list(manifest.jobs)
    results: dict[str, JobResult] = {}

    def done(r: JobResult) -> None:
        results[r.name] = r
        if on_done:
            on_done(r)

    if executor == "dask":
        _run_dask(todo, n, scheduler, on_start, done)
    elif executor != "process":
        raise AuvidError(f"--executor {executor!r}: use process or dask")
    elif n == 1 or len(todo) == 1:
        for j in todo:
            if on_start:
                on_start(j.name)
            done(run_job(j))
    else:
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor, as_completed

        if os.name == "posix":
            _warm_imports()  # forked workers inherit them instead of importing each its own
        ctx = multiprocessing.get_context("fork" if os.name == "posix" else "spawn")
        with ProcessPoolExecutor(max_workers=min(n, len(todo)), mp_context=ctx) as pool:
            futs = {}
            for j in todo:
                if on_start:
                    on_start(j.name)
                futs[pool.submit(run_job, j)] = j
            for f in as_completed(futs):
                done(f.result())
    return [results[j.name] for j in todo]


def _warm_imports() -> None:
    """Import what every job needs (about 2 s of scipy, python-control, mcap) once."""
    import control  # noqa: F401
    import mcap_ros2.decoder  # noqa: F401
    import scipy.optimize  # noqa: F401
    import scipy.signal  # noqa: F401

    import auvid.logs.mcaplog  # noqa: F401
    import auvid.pipeline  # noqa: F401


def _run_dask(
    todo: list[Job],
    n: int,
    scheduler: str | None,
    on_start: Callable[[str], None] | None,
    done: Callable[[JobResult], None],
) -> None:
    try:
        from dask.distributed import Client, LocalCluster, as_completed
    except ImportError:
        raise AuvidError(
            "--executor dask needs Dask: pip install 'auvid[dask]' (dask and distributed)"
        ) from None
    cluster = None
    if scheduler is None:
        cluster = LocalCluster(
            n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None
        )
    try:
        with Client(scheduler or cluster) as client:
            futs = []
            for j in todo:
                if on_start:
                    on_start(j.name)
                futs.append(client.submit(run_job, j, pure=False, key=f"auvid-{j.name}"))
            for f in as_completed(futs):
                done(f.result())
    except OSError as e:
        raise AuvidError(
            f"--scheduler {scheduler}: cannot reach the Dask scheduler ({e})"
        ) from None
    finally:
        if cluster is not None:
            cluster.close()
