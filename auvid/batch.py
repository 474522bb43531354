"""Batch runs over payload configurations: fit and design each, in parallel, with gates.

A manifest (TOML) lists the configurations (name, logs, config) with the design settings and
the gates a team accepts; or each log config names its own ``logs``. Every configuration runs
in its own process (or on a Dask cluster); one that fails is reported with its one-line error
and never stops the others. Results come back in manifest order, whatever the parallelism.

Exit codes (``exit_code``): 0 all ran and passed, 1 a configuration failed to run, 3 a gate
failed (1 wins when both happen).
"""

from __future__ import annotations

import csv
import io
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any

from auvid.config import DesignSettings, _check_keys, _number, read_toml
from auvid.errors import AuvidError, ConfigError

__all__ = [
    "Gates",
    "Job",
    "Manifest",
    "load_manifest",
    "manifest_from_configs",
    "run_job",
    "run_batch",
    "write_outputs",
    "exit_code",
    "EXIT_OK",
    "EXIT_RUN_FAILED",
    "EXIT_GATE_FAILED",
]

EXIT_OK, EXIT_RUN_FAILED, EXIT_GATE_FAILED = 0, 1, 3


@dataclass(frozen=True)
class Gates:
    """What a configuration must reach. ``flown``: which gains would be flown ("robust", or
    "nominal"); robust falls back to nominal when no robust gains exist."""

    min_phase_margin_deg: float | None = None
    max_delta: float | None = None
    require_robust_feasible: bool = False
    flown: str = "robust"

    def to_dict(self) -> dict[str, Any]:
        return {f.name: getattr(self, f.name) for f in fields(self)}


@dataclass(frozen=True)
class Job:
    """One configuration to fit and design."""

    name: str
    logs: tuple[str, ...]
    config: str | None
    design: DesignSettings | None
    gates: Gates


@dataclass(frozen=True)
class Manifest:
    jobs: tuple[Job, ...]
    source: str
    gates: Gates = field(default_factory=Gates)


def _gates(where: str, t: dict[str, Any]) -> Gates:
    _check_keys(where, t, [f.name for f in fields(Gates)])
    flown = t.get("flown", "robust")
    if flown not in ("robust", "nominal"):
        raise ConfigError(f'{where}: flown = {flown!r}; use "robust" or "nominal"')
    rrf = t.get("require_robust_feasible", False)
    if not isinstance(rrf, bool):
        raise ConfigError(f"{where}: require_robust_feasible = {rrf!r} must be true or false")
    return Gates(
        min_phase_margin_deg=(
            None
            if t.get("min_phase_margin_deg") is None
            else _number(where, "min_phase_margin_deg", t["min_phase_margin_deg"])
        ),
        max_delta=None
        if t.get("max_delta") is None
        else _number(where, "max_delta", t["max_delta"]),
        require_robust_feasible=rrf,
        flown=flown,
    )


def _design(where: str, t: dict[str, Any]) -> DesignSettings:
    names = [f.name for f in fields(DesignSettings)]
    _check_keys(where, t, names)
    return DesignSettings(**{k: _number(where, k, v) for k, v in t.items()})


def load_manifest(path: str | Path) -> Manifest:
    """Read a batch manifest; log and config paths are relative to the manifest's folder."""
    p = Path(path)
    data = read_toml(p)
    w = str(p)
    _check_keys(w, data, ("design", "gates", "configuration"))
    design = _design(f"{w} [design]", data["design"]) if "design" in data else None
    gates = _gates(f"{w} [gates]", data.get("gates", {}))
    entries = data.get("configuration", [])
    if not isinstance(entries, list) or not entries:
        raise ConfigError(f"{w}: no [[configuration]] entries; add one per payload configuration")
    jobs = []
    seen: set[str] = set()
    for i, e in enumerate(entries):
        we = f"{w} [[configuration]] #{i + 1}"
        if not isinstance(e, dict):
            raise ConfigError(f"{we}: must be a table")
        _check_keys(we, e, ("name", "logs", "config"))
        name = e.get("name")
        if not isinstance(name, str) or not name:
            raise ConfigError(f"{we}: needs a name")
        if name in seen:
            raise ConfigError(f"{we}: name {name!r} is used twice; names must be unique")
        seen.add(name)
        logs = e.get("logs", [])
        logs = [logs] if isinstance(logs, str) else logs
        if not isinstance(logs, list) or not logs or not all(isinstance(x, str) for x in logs):
            raise ConfigError(f"{we} ({name}): logs must be a list of one or more log files")
        cfg = e.get("config")
        if cfg is not None and not isinstance(cfg, str):
            raise ConfigError(f"{we} ({name}): config must be a file path")
        jobs.append(
            Job(
                name=name,
                logs=tuple(str(p.parent / x) for x in logs),
                config=str(p.parent / cfg) if cfg else None,
                design=design,
                gates=gates,
            )
        )
    return Manifest(tuple(jobs), w, gates)


def manifest_from_configs(paths: list[Path]) -> Manifest:
    """A manifest from log configs that list their own ``logs``."""
    from auvid.config import load_log_config

    jobs = []
    for p in paths:
        cfg = load_log_config(p)
        if not cfg.logs:
            raise ConfigError(f'{p}: lists no logs; add logs = ["..."] or use a manifest')
        jobs.append(Job(cfg.name, cfg.logs, str(p), None, Gates()))
    return Manifest(tuple(jobs), ", ".join(str(p) for p in paths))


def with_overrides(m: Manifest, design: dict[str, float], gates: dict[str, Any]) -> Manifest:
    """Command-line design settings and gates win over the manifest's."""
    jobs = []
    for j in m.jobs:
        d = j.design
        if design:
            d = replace(d or DesignSettings(), **design)
        jobs.append(replace(j, design=d, gates=replace(j.gates, **gates)))
    return replace(m, jobs=tuple(jobs), gates=replace(m.gates, **gates))


def _evaluate_gates(design: dict[str, Any], gates: Gates) -> tuple[str, list[dict[str, Any]]]:
    flown = gates.flown
    if flown == "robust" and (design.get("robust") or {}).get("Kp") is None:
        flown = "nominal"
    model = "third_order" if "third_order" in design["margins"][flown] else "second_order"
    out = []
    if gates.min_phase_margin_deg is not None:
        pm = design["margins"][flown][model]["phase_margin_deg"]
        ok = pm is not None and pm >= gates.min_phase_margin_deg
        stable = design["margins"][flown][model]["closed_loop_stable"]
        out.append(
            {
                "gate": "min_phase_margin_deg",
                "limit": gates.min_phase_margin_deg,
                "value": pm,
                "passed": bool(ok and stable),
                "detail": f"{flown} gains on the {model.replace('_', '-')} model",
            }
        )
    if gates.max_delta is not None:
        d = (design.get("l2") or {}).get("delta")
        out.append(
            {
                "gate": "max_delta",
                "limit": gates.max_delta,
                "value": d,
                "passed": d is not None and d <= gates.max_delta,
                "detail": "Delta(G0, G3), L2 (40)",
            }
        )
    if gates.require_robust_feasible:
        f = bool((design.get("robust") or {}).get("feasible"))
        out.append(
            {
                "gate": "require_robust_feasible",
                "limit": True,
                "value": f,
                "passed": f,
                "detail": "Proposition 6.1 assumptions and (22)",
            }
        )
    return flown, out


def run_job(job: Job) -> dict[str, Any]:
    """Fit and design one configuration; never raises: failures come back as an error line."""
    t0 = time.perf_counter()
    try:
        return {**_run(job), "seconds": time.perf_counter() - t0}
    except AuvidError as e:
        msg = " ".join(str(e).split())
    except Exception as e:  # a bug must not stop the other configurations either
        msg = f"internal error ({type(e).__name__}: {e}); please report it"
    return {
        "name": job.name,
        "ok": False,
        "error": msg,
        "seconds": time.perf_counter() - t0,
        "gates": [],
        "gates_passed": None,
    }


def _run(job: Job) -> dict[str, Any]:
    from auvid.config import load_log_config
    from auvid.design import design
    from auvid.fit import controller_from_config, fit_logs
    from auvid.logs import read_log
    from auvid.modelfile import parse_models
    from auvid.report.fitreport import fit_report
    from auvid.report.jsonio import clean, envelope

    cfg = load_log_config(job.config) if job.config else None
    logs = []
    t0 = time.perf_counter()
    for path in job.logs:
        flog, used = read_log(path, cfg)
        logs.append(flog)
        cfg = cfg or used  # every log of a configuration is read with the same config
    assert cfg is not None
    t_read = time.perf_counter() - t0
    result = fit_logs(
        logs,
        controller_from_config(cfg.controller),
        cfg.fit.tau_s,
        cfg.fit.starts,
        0.0,
        cfg.fit.estimate_trim,
    )
    timing = {"read_s": t_read, "fit_s": result.fit_s, "total_s": time.perf_counter() - t0}
    fit_rep = fit_report(logs[0], cfg, result, timing)
    fit_rep["logs"] = [lg.to_dict() for lg in logs]
    ds = job.design or cfg.design
    pair = parse_models(fit_rep, f"{job.name} fit")
    d = design(pair.second_order, pair.third_order, ds.f0_hz, ds.damping, ds.safety)
    design_rep = clean(envelope("design", {"model": pair.to_dict(), **d.to_dict()}))
    flown, gates = _evaluate_gates(design_rep, job.gates)
    return {
        "name": job.name,
        "ok": True,
        "error": None,
        "fit": fit_rep,
        "design": design_rep,
        "flown": flown,
        "gates": gates,
        "gates_passed": all(g["passed"] for g in gates),
    }


def run_batch(
    manifest: Manifest,
    jobs: int | None = None,
    executor: str = "process",
    scheduler: str | None = None,
    on_start: Callable[[str], None] | None = None,
    on_done: Callable[[dict[str, Any]], None] | None = None,
) -> list[dict[str, Any]]:
    """Run every job; results in manifest order. ``executor``: "process" or "dask"."""
    import os

    n = jobs or os.cpu_count() or 1
    todo = list(manifest.jobs)
    results: dict[str, dict[str, Any]] = {}

    def done(r: dict[str, Any]) -> None:
        results[r["name"]] = r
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

    import auvid.design  # noqa: F401
    import auvid.fit  # noqa: F401
    import auvid.logs.mcaplog  # noqa: F401


def _run_dask(
    todo: list[Job],
    n: int,
    scheduler: str | None,
    on_start: Callable[[str], None] | None,
    done: Callable[[dict[str, Any]], None],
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


def _num(x: Any, fmt: str) -> str:
    return "" if x is None else format(x, fmt)


def summary_rows(results: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """One flat row per configuration for summary.csv / summary.md."""
    rows = []
    for r in results:
        row: dict[str, Any] = {
            "name": r["name"],
            "status": "ok" if r["ok"] else "failed",
            "error": r["error"] or "",
        }
        if r["ok"]:
            f, d = r["fit"], r["design"]
            so, em, l2 = f["second_order"], f.get("error_model") or {}, f["l2"]
            rb = d.get("robust") or {}
            row.update(
                {
                    "J2_deg": so["J"],
                    "J3_deg": f["third_order"]["J"],
                    "delta": l2["delta"],
                    "A33": so["A33"],
                    "A34": so["A34"],
                    "B31": so["B31"],
                    **{k: em.get(k) for k in ("dA33", "dA34", "dB31", "pe", "ze")},
                    "Kp_nominal": d["nominal"]["Kp"],
                    "Kd_nominal": d["nominal"]["Kd"],
                    "gamma_p": rb.get("gamma_p"),
                    "gamma_d": rb.get("gamma_d"),
                    "Kp_robust": rb.get("Kp"),
                    "Kd_robust": rb.get("Kd"),
                    "robust_feasible": rb.get("feasible"),
                }
            )
            for g in ("nominal", "robust"):
                for m in ("second_order", "third_order"):
                    mm = d["margins"].get(g, {}).get(m) or {}
                    tag = f"{g}_{'G0' if m == 'second_order' else 'G3'}"
                    row[f"pm_deg_{tag}"] = mm.get("phase_margin_deg")
                    row[f"fa_hz_{tag}"] = mm.get("actuator_bandwidth_hz")
            row["flown"] = r["flown"]
            row["verdict"] = f["verdict"]
            row["flags"] = "; ".join(f.get("flags", []))
        row["gates"] = "; ".join(
            f"{g['gate']} {'pass' if g['passed'] else 'FAIL'} ({g['value']} vs {g['limit']})"
            for g in r["gates"]
        )
        row["seconds"] = r["seconds"]
        rows.append(row)
    return rows


def _markdown(results: list[dict[str, Any]], manifest: Manifest) -> str:
    lines = [
        "# auvid batch",
        "",
        f"Manifest: `{manifest.source}`. Gates: {_gate_text(manifest.gates)}.",
        "",
        "| configuration | status | J2 / J3 [deg] | Delta | A33, A34, B31 "
        "| dA33, dA34, dB31, pe, ze | nominal Kp, Kd | robust gamma_p, gamma_d / Kp, Kd "
        "| PM [deg] / fa [Hz] nominal G0, G3 | PM [deg] / fa [Hz] robust G0, G3 | gates |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r, row in zip(results, summary_rows(results), strict=True):
        if not r["ok"]:
            lines.append(f"| {r['name']} | **failed** | {r['error']} | | | | | | | | |")
            continue

        def pf(tag: str, row: dict[str, Any] = row) -> str:
            return f"{_num(row[f'pm_deg_{tag}'], '.1f')} / {_num(row[f'fa_hz_{tag}'], '.2f')}"

        em = ", ".join(_num(row[k], ".3f") for k in ("dA33", "dA34", "dB31", "pe", "ze"))
        gates = (
            "<br>".join(f"{'pass' if g['passed'] else '**FAIL**'} {g['gate']}" for g in r["gates"])
            or "none"
        )
        rob = (
            f"{_num(row['gamma_p'], '.3f')}, {_num(row['gamma_d'], '.3f')} / "
            f"{_num(row['Kp_robust'], '.3f')}, {_num(row['Kd_robust'], '.3f')}"
            + ("" if row["robust_feasible"] else " (not feasible)")
        )
        lines.append(
            f"| {r['name']} | ok | {row['J2_deg']:.3f} / {row['J3_deg']:.3f} | "
            f"{_num(row['delta'], '.3f')} | {row['A33']:.3f}, {row['A34']:.3f}, {row['B31']:.3f} "
            f"| {em} | {row['Kp_nominal']:.3f}, {row['Kd_nominal']:.3f} | {rob} | "
            f"{pf('nominal_G0')}, {pf('nominal_G3')} | {pf('robust_G0')}, {pf('robust_G3')} | "
            f"{gates} |"
        )
    lines.append("")
    for r in results:
        if r["ok"]:
            lines.append(f"- **{r['name']}**: {r['fit']['verdict']}")
            lines += [f"  - flag: {flag}" for flag in r["fit"].get("flags", [])]
    return "\n".join(lines) + "\n"


def _gate_text(g: Gates) -> str:
    parts = []
    if g.min_phase_margin_deg is not None:
        parts.append(f"PM >= {g.min_phase_margin_deg:g} deg ({g.flown} gains, third-order model)")
    if g.max_delta is not None:
        parts.append(f"Delta <= {g.max_delta:g}")
    if g.require_robust_feasible:
        parts.append("robust design feasible")
    return ", ".join(parts) or "none"


def _junit(results: list[dict[str, Any]]) -> str:
    from xml.sax.saxutils import quoteattr

    cases = []
    failures = 0
    for r in results:
        t = f"{r['seconds']:.3f}"
        if not r["ok"]:
            failures += 1
            cases.append(
                f'  <testcase classname="auvid.batch.{r["name"]}" name="run" time="{t}">'
                f"<failure message={quoteattr(r['error'])}/></testcase>"
            )
            continue
        cases.append(f'  <testcase classname="auvid.batch.{r["name"]}" name="run" time="{t}"/>')
        for g in r["gates"]:
            body = ""
            if not g["passed"]:
                failures += 1
                msg = f"{g['gate']}: {g['value']} against {g['limit']} ({g['detail']})"
                body = f"<failure message={quoteattr(msg)}/>"
            cases.append(
                f'  <testcase classname="auvid.batch.{r["name"]}" '
                f'name="{g["gate"]}">{body}</testcase>'
            )
    head = (
        f'<?xml version="1.0" encoding="utf-8"?>\n<testsuite name="auvid batch" '
        f'tests="{len(cases)}" failures="{failures}">'
    )
    return "\n".join([head, *cases, "</testsuite>"]) + "\n"


def write_outputs(
    results: list[dict[str, Any]], manifest: Manifest, out_dir: Path, junit: Path | None
) -> list[Path]:
    """Each configuration's fit and design report, summary.json/.csv/.md, JUnit XML."""
    from auvid.report.jsonio import envelope, write_json_atomic, write_text_atomic

    written = []
    for r in results:
        if r["ok"]:
            written.append(write_json_atomic(out_dir / f"{r['name']}.fit.json", r["fit"]))
            written.append(write_json_atomic(out_dir / f"{r['name']}.design.json", r["design"]))
    summary = envelope(
        "batch",
        {
            "manifest": manifest.source,
            "gates": manifest.gates.to_dict(),
            "exit_code": exit_code(results),
            "configurations": [
                {k: v for k, v in r.items() if k not in ("fit", "design")}
                | (
                    {
                        "fit_report": f"{r['name']}.fit.json",
                        "design_report": f"{r['name']}.design.json",
                    }
                    if r["ok"]
                    else {}
                )
                for r in results
            ],
            "rows": summary_rows(results),
        },
    )
    written.append(write_json_atomic(out_dir / "summary.json", summary))
    rows = summary_rows(results)
    keys: list[str] = []
    for row in rows:
        keys += [k for k in row if k not in keys]
    buf = io.StringIO()
    wr = csv.DictWriter(buf, fieldnames=keys, lineterminator="\n")
    wr.writeheader()
    for row in rows:
        wr.writerow(
            {
                k: (
                    ""
                    if v is None
                    else (f"{v:.6g}" if isinstance(v, float) and math.isfinite(v) else v)
                )
                for k, v in row.items()
            }
        )
    written.append(write_text_atomic(out_dir / "summary.csv", buf.getvalue()))
    written.append(write_text_atomic(out_dir / "summary.md", _markdown(results, manifest)))
    if junit is not None:
        written.append(write_text_atomic(junit, _junit(results)))
    return written


def exit_code(results: list[dict[str, Any]]) -> int:
    if any(not r["ok"] for r in results):
        return EXIT_RUN_FAILED
    if any(not r["gates_passed"] for r in results):
        return EXIT_GATE_FAILED
    return EXIT_OK
