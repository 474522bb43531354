"""Running a manifest: each configuration fitted and designed through :func:`auvid.fit` and
:func:`auvid.design`, in its own process (or on a Dask cluster). One that fails comes back
with its one-line error and never stops the others; results come back in manifest order,
whatever the parallelism."""

from __future__ import annotations

import contextlib
import re
import signal
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import replace
from pathlib import Path
from typing import Any

from auvid.batch.cache import job_key, load_entry, store_entry
from auvid.batch.gates import evaluate_gates
from auvid.batch.result import JobResult
from auvid.bounds import MAX_JOBS_PER_CORE, check
from auvid.config.manifest import Job, Manifest
from auvid.errors import AuvidError, checked_keywords
from auvid.numeric import is_whole
from auvid.pipeline import Design, FitRun
from auvid.threads import one_thread

__all__ = ["run_job", "run_batch", "check_executor", "check_jobs"]


@one_thread
def run_job(job: Job, plots: bool = False) -> JobResult:
    """Fit and design one configuration; never raises: failures come back as an error line.
    One BLAS thread: workers x threads stay within the cores, whatever the executor.
    ``plots``: also draw its figures (in the worker, so that they are drawn in parallel);
    a figure that cannot be drawn is left out (a page draws it again), never a failure."""
    from auvid.config import load_log_config
    from auvid.pipeline import design, fit

    t0 = time.perf_counter()
    try:
        cfg = load_log_config(job.config) if job.config else None
        run = fit(list(job.logs), cfg)
        d = design(run, settings=job.design)
        flown, gates = evaluate_gates(d, job.gates)
        seconds = time.perf_counter() - t0
        figures = _figures(run, d) if plots else None
        return JobResult(job.name, True, None, seconds, run, d, flown, tuple(gates), figures)
    except AuvidError as e:
        msg = " ".join(str(e).split())
    except Exception as e:  # a bug must not stop the other configurations either
        msg = f"internal error ({type(e).__name__}: {e}); please report it"
    return JobResult(job.name, False, msg, time.perf_counter() - t0)


def _figures(run: FitRun, d: Design) -> dict[str, bytes] | None:
    from auvid.pipeline.fitrun import run_fit_figures
    from auvid.report.figureset import design_figures

    try:
        figs = dict(run_fit_figures(run))
        figs.update({f"design.{k}": v for k, v in design_figures(d.to_dict()).items()})
    except Exception:  # drawing is a convenience: the page draws what is missing
        return None
    return figs


def check_executor(executor: str, scheduler: str | None) -> None:
    """Refuse, before any work, an executor or scheduler that cannot run a batch."""
    if executor not in EXECUTORS:
        raise AuvidError(f"--executor {executor!r}: use process or dask")
    if scheduler is None:
        return
    if executor != "dask":
        raise AuvidError(
            f"--scheduler {scheduler!r} is the address of a Dask scheduler: add --executor dask, "
            "or drop --scheduler"
        )
    m = _ADDRESS.match(scheduler)
    if m is None or not 0 < int(m.group("port")) < 65536:
        raise AuvidError(
            f"--scheduler {scheduler!r}: not a Dask scheduler address; give one such as "
            "tcp://10.0.0.5:8786"
        )


EXECUTORS = ("process", "dask")
_ADDRESS = re.compile(
    r"^(?:(?:tcp|tls|ws|wss|ucx)://)?"
    r"(?:[A-Za-z0-9](?:[A-Za-z0-9._-]{0,252})|\[[0-9A-Fa-f:.]+\]):(?P<port>\d{1,5})/?$"
)


def check_jobs(jobs: int | None, scheduler: str | None) -> int | None:
    """``jobs`` within the bounds table's range and, on this machine (no dask scheduler
    address), at most :data:`~auvid.bounds.MAX_JOBS_PER_CORE` per core."""
    import os

    if jobs is None:
        return None
    if not is_whole(jobs):
        raise AuvidError.bad_value("jobs", jobs, "give a whole number of jobs")
    jobs = check("jobs", jobs, param="jobs", error=AuvidError)
    cores = os.cpu_count() or 1
    if scheduler is None and jobs > MAX_JOBS_PER_CORE * cores:
        raise AuvidError.bad_value(
            "jobs",
            jobs,
            f"this machine has {cores} cores; a process per configuration allows at most "
            f"{MAX_JOBS_PER_CORE} per core, {MAX_JOBS_PER_CORE * cores}, at once (each holds "
            "its logs)",
        )
    return int(jobs)


@checked_keywords
def run_batch(
    manifest: Manifest,
    jobs: int | None = None,
    executor: str = "process",
    scheduler: str | None = None,
    on_start: Callable[[str], None] | None = None,
    on_done: Callable[[JobResult], None] | None = None,
    plots: bool = False,
    cache: str | Path | None = None,
    resume: bool = False,
) -> list[JobResult]:
    """Run every configuration of ``manifest``; results in manifest order. ``plots``: each
    result also carries its figures (``JobResult.figures``), drawn in the workers.

    ``cache``: a folder where each configuration that ran is kept as it finishes
    (:mod:`auvid.batch.cache`); ``resume``: take from it every configuration whose logs,
    config and settings are unchanged (``JobResult.resumed``), and run only the others.

    ``executor``: "process" (this machine, ``jobs`` processes, default the number of cores)
    or "dask" (``scheduler`` address, or a local cluster). Each configuration runs in a
    process of its own: one that dies (the out-of-memory killer, a crash in a library)
    fails that configuration with a message, and the others complete.
    """
    import os

    if not isinstance(manifest, Manifest):
        raise AuvidError(
            f"run_batch: give a Manifest (auvid.load_manifest(path)), not {type(manifest).__name__}"
        )
    for name, fn in (("on_start", on_start), ("on_done", on_done)):
        if fn is not None and not callable(fn):
            raise AuvidError(f"run_batch: {name} must be a function")
    check_executor(executor, scheduler)
    jobs = check_jobs(jobs, scheduler)
    if resume and cache is None:
        raise AuvidError("run_batch: resume=True needs the cache folder a run kept (cache=)")
    n = jobs or os.cpu_count() or 1
    every = list(manifest.jobs)
    folder = None if cache is None else Path(cache)
    keys = [job_key(j, plots) for j in every] if folder is not None else []
    results: dict[int, JobResult] = {}
    if resume and folder is not None:
        for i, j in enumerate(every):
            kept = load_entry(folder, j, keys[i])
            if kept is not None:
                results[i] = replace(kept, resumed=True)
                if on_done:
                    on_done(results[i])
    index = [i for i in range(len(every)) if i not in results]
    todo = [every[i] for i in index]

    def done(k: int, r: JobResult) -> None:
        i = index[k]
        results[i] = r
        if folder is not None and r.ok:
            store_entry(folder, every[i], keys[i], r)
        if on_done:
            on_done(r)

    if not todo:  # every configuration resumed
        return [results[i] for i in range(len(every))]
    if executor == "dask":
        _run_dask(todo, n, scheduler, on_start, done, plots)
    elif os.name != "posix" and n == 1:
        for i, j in enumerate(todo):
            if on_start:
                on_start(j.name)
            done(i, run_job(j, plots))
    else:
        _run_processes(todo, n, on_start, done, plots)
    return [results[i] for i in range(len(every))]


def _die_with(parent: int) -> None:
    """End this worker when the batch process ``parent`` dies, however it dies (SIGKILL
    included): Linux kills it then (``PR_SET_PDEATHSIG``); a parent already gone ends it now.
    Elsewhere a worker finishes its one configuration and finds no one to send it to."""
    import ctypes
    import os
    import sys

    if sys.platform.startswith("linux"):
        try:
            ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
        except (OSError, AttributeError):
            pass
    if os.getppid() != parent:
        os._exit(1)


def _child(job: Job, conn: Any, plots: bool = False, parent: int | None = None) -> None:
    """A worker process: run one configuration, send its result back. Ctrl-C goes to the
    parent, which stops the workers; SIGTERM ends a worker at once, and the parent's death
    (``parent``, its pid) too. It leaves by os._exit: forked beside the progress bar's
    thread, it must not touch the inherited stdio locks that a normal exit would flush
    through."""
    import os
    import signal

    if parent is not None:
        _die_with(parent)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    for sig in (signal.SIGTERM, getattr(signal, "SIGHUP", None)):
        if sig is not None:
            signal.signal(sig, signal.SIG_DFL)
    code = 1
    try:
        result = run_job(job, plots)
        try:
            conn.send(result)
        except Exception as e:  # a result that does not pickle is a bug; say so
            conn.send(JobResult(job.name, False, f"internal error (result: {e})", result.seconds))
        code = 0
    finally:
        conn.close()
        if os.name == "posix":
            os._exit(code)


def _death(exitcode: int | None) -> str:
    """Why a worker process ended without a result, in words."""
    import signal

    if exitcode is not None and exitcode < 0:
        try:
            name = signal.Signals(-exitcode).name
        except ValueError:
            name = f"signal {-exitcode}"
        why = " (the out-of-memory killer sends it)" if name == "SIGKILL" else ""
        return f"its worker process was killed by {name}{why}; the other configurations ran"
    return f"its worker process ended (exit code {exitcode}) without a result"


def _run_processes(
    todo: list[Job],
    n: int,
    on_start: Callable[[str], None] | None,
    done: Callable[[int, JobResult], None],
    plots: bool = False,
) -> None:
    """Each job in a process of its own, ``n`` at a time; a dead process fails its job only."""
    import multiprocessing
    import os
    import sys
    from multiprocessing.connection import wait

    if os.name == "posix":
        _warm_imports(plots)  # forked workers inherit them instead of importing each its own
    ctx = multiprocessing.get_context("fork" if os.name == "posix" else "spawn")
    pending = list(enumerate(todo))
    running: dict[int, tuple[Job, Any, Any, float]] = {}  # index -> job, process, pipe, t0
    try:
        while pending or running:
            while pending and len(running) < n:
                i, j = pending.pop(0)
                if on_start:
                    on_start(j.name)
                recv, send = ctx.Pipe(duplex=False)
                proc = ctx.Process(  # type: ignore[attr-defined]
                    target=_child, args=(j, send, plots, os.getpid()), daemon=True
                )
                sys.stdout.flush()
                sys.stderr.flush()  # a fork must not write buffered text twice
                proc.start()
                send.close()
                running[i] = (j, proc, recv, time.perf_counter())
            ready = wait([w for _, p, c, _ in running.values() for w in (c, p.sentinel)])
            for i in [
                i for i, (_, p, c, _) in running.items() if c in ready or p.sentinel in ready
            ]:
                j, proc, conn, t0 = running.pop(i)
                result = None
                try:
                    if conn.poll():
                        result = conn.recv()
                except (EOFError, OSError):
                    result = None
                except Exception as e:  # unpickling failed
                    result = JobResult(j.name, False, f"internal error ({e})", 0.0)
                conn.close()
                proc.join()
                if result is None:
                    result = JobResult(
                        j.name, False, _death(proc.exitcode), time.perf_counter() - t0
                    )
                proc.close()
                done(i, result)
    finally:
        for _, proc, conn, _ in running.values():  # interrupted: stop what still runs
            proc.kill()
            proc.join()
            conn.close()


def _warm_imports(plots: bool = False) -> None:
    """Import what every job needs (about 2 s of scipy, python-control, mcap) once; and
    matplotlib (half a second) when the jobs draw."""
    import control  # noqa: F401
    import mcap_ros2.decoder  # noqa: F401
    import scipy.optimize  # noqa: F401
    import scipy.signal  # noqa: F401

    import auvid.logs.readers.mcap.read  # noqa: F401
    import auvid.pipeline  # noqa: F401

    if plots:
        import matplotlib  # noqa: F401

        from auvid.report.plots import STYLE  # noqa: F401

        matplotlib.use("Agg")
        import matplotlib.pyplot  # noqa: F401


@contextlib.contextmanager
def _forked_without_interrupts() -> Iterator[None]:
    """Workers forked meanwhile inherit SIGINT ignored: Ctrl-C reaches this process, which
    stops the cluster, rather than every worker mid-task (each printing its traceback).
    Only the main thread may set handlers; elsewhere nothing changes."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)


def _quiet_dask_logs() -> contextlib.ExitStack:
    """Dask's own warnings (a worker killed at shutdown, a task cancelled by Ctrl-C) while
    auvid runs the jobs: auvid reports each job's outcome itself. Restored on exit."""
    import logging

    stack = contextlib.ExitStack()
    for name in ("distributed", "tornado"):
        lg = logging.getLogger(name)
        level = lg.level
        lg.setLevel(logging.ERROR)
        stack.callback(lg.setLevel, level)
    return stack


def _run_dask(
    todo: list[Job],
    n: int,
    scheduler: str | None,
    on_start: Callable[[str], None] | None,
    done: Callable[[int, JobResult], None],
    plots: bool = False,
) -> None:
    try:
        from dask.distributed import Client, LocalCluster, as_completed
    except ImportError:
        raise AuvidError(
            "--executor dask needs Dask: pip install 'auvid[dask]' (dask and distributed)"
        ) from None
    with _quiet_dask_logs():  # before the workers fork: they inherit the levels
        cluster = None
        try:
            if scheduler is None:
                # the workers are forked from this process with everything a job needs imported
                # once (as the process pool's are), not spawned to import it each: a local
                # cluster then costs about what the pool does
                import dask

                _warm_imports(plots)
                with (
                    dask.config.set({"distributed.worker.multiprocessing-method": "fork"}),
                    _forked_without_interrupts(),
                ):
                    cluster = LocalCluster(
                        n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None
                    )
            client = Client(scheduler or cluster, timeout="10s")
        except (OSError, ValueError, TypeError) as e:  # TimeoutError is an OSError
            if cluster is not None:
                cluster.close()
            what = (
                f"cannot reach the Dask scheduler {scheduler}"
                if scheduler
                else ("cannot start a local Dask cluster")
            )
            raise AuvidError(
                f"--executor dask: {what} ({type(e).__name__}: {' '.join(str(e).split())[:200]})"
            ) from None
        try:
            with client:
                futs = {}
                for i, j in enumerate(todo):
                    if on_start:
                        on_start(j.name)
                    f = client.submit(run_job, j, plots, pure=False, key=f"auvid-{i}")
                    futs[f.key] = (f, i, j, time.perf_counter())
                for f in as_completed([f for f, _, _, _ in futs.values()]):
                    _, i, j, t0 = futs[f.key]
                    try:
                        r = f.result()
                    except Exception as e:  # the worker died (KilledWorker) or the task was lost
                        r = JobResult(
                            j.name,
                            False,
                            f"the Dask worker running it failed ({type(e).__name__}: "
                            f"{' '.join(str(e).split())[:200]}); the other configurations ran",
                            time.perf_counter() - t0,
                        )
                    done(i, r)
        finally:
            if cluster is not None:
                cluster.close()
