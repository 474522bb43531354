"""Untrusted logs cannot exhaust the machine: in every format, a header claiming a huge
message, array or string, a chunk that decompresses without bound, and deep or recursive
message definitions are read or refused in one line, by ``auvid inspect`` run as a user runs
it, in a child process under a 1 GB address-space limit and a 10 s CPU-time limit (the
issue's bounds for any input up to 10 MB). A limit reached kills the child (or fails its
allocation), so a case that outgrows them fails here instead of passing on a large machine.
Each builder is in :mod:`tests.hostile.hostile_files`."""

from __future__ import annotations

import json
import os
import resource
import subprocess
import sys
from pathlib import Path

import pytest

from . import hostile_files as hf

MEMORY_BYTES = 1_000_000_000  # the bound on peak memory
# CPU time, not the clock's: the bound holds on a loaded machine (a soft limit: SIGXCPU)
CPU_S = 10


def _limited() -> None:
    resource.setrlimit(resource.RLIMIT_AS, (MEMORY_BYTES, MEMORY_BYTES))
    resource.setrlimit(resource.RLIMIT_CPU, (CPU_S, CPU_S + 5))


def _inspect_limited(root: Path, log: Path, config: Path | None) -> subprocess.CompletedProcess:
    args = [sys.executable, "-m", "auvid", "inspect", str(log), "--json"]
    if config is not None:
        args += ["--config", str(config)]
    return subprocess.run(
        args,
        cwd=root,
        capture_output=True,
        text=True,
        preexec_fn=_limited,  # noqa: PLW1509 (no threads in the test process)
        env={k: v for k, v in os.environ.items() if not k.startswith("AUVID_")},
        timeout=600,  # the clock's, for a child that hangs: CPU_S bounds its work
        check=False,
    )


CASES = {
    # ROS 1 bags: claims rosbags would allocate, definitions it would recurse through
    "bag: a float64[] and a string claiming 4 GB each": (hf.bag_huge_claims, ".bag", "bag"),
    "bag: 2^32 - 1 elements of no bytes": (hf.bag_empty_elements, ".bag", "bag"),
    "bag: definitions 5000 types deep": (hf.bag_deep_definitions, ".bag", "bag"),
    "bag: definitions that contain themselves": (hf.bag_recursive_definitions, ".bag", "bag"),
    "bag: an lz4 chunk expanding to 1.5 GB": (hf.bag_lz4_bomb, ".bag", "bag"),
    # MCAP
    "mcap: a zstd chunk expanding to 256 MB": (hf.mcap_bomb, ".mcap", None),
    "mcap: a cdr sequence claiming 2^32 elements": (
        lambda p: hf.mcap_cdr_claims(p, "float64[] data\n"),
        ".mcap",
        "cdr",
    ),
    "mcap: a schema 5000 types deep": (
        lambda p: hf.mcap_cdr_claims(p, hf.nested_msgdef([f"hostile/T{i}" for i in range(5000)])),
        ".mcap",
        "cdr",
    ),
    "mcap: a schema that contains itself": (
        lambda p: hf.mcap_cdr_claims(p, hf.nested_msgdef(["hostile/A", "hostile/B", "hostile/A"])),
        ".mcap",
        "cdr",
    ),
    # PX4 ULog: formats whose layout would be huge, deep or recursive
    "ulog: a format of 65535^3 floats": (
        lambda p: hf.ulog(
            p,
            [
                "vehicle_attitude:uint64_t timestamp;B[65535] b;",
                "B:C[65535] c;",
                "C:float[65535] x;",
            ],
            bytes(64),
        ),
        ".ulg",
        None,
    ),
    "ulog: formats that contain themselves": (
        lambda p: hf.ulog(
            p, ["vehicle_attitude:uint64_t timestamp;A[2] a;", "A:A[2] a;"], bytes(64)
        ),
        ".ulg",
        None,
    ),
    "ulog: formats 3000 deep": (
        lambda p: hf.ulog(
            p,
            ["vehicle_attitude:uint64_t timestamp;T0 t;"]
            + [f"T{i}:T{i + 1} t;" for i in range(3000)]
            + ["T3000:float a;"],
            bytes(64),
        ),
        ".ulg",
        None,
    ),
    # ArduPilot DataFlash: its lengths are a byte each; the most records 10 MB can hold
    "dataflash: 3.3 million 3-byte records": (hf.dataflash_tiny_records, ".bin", None),
    # MAVLink telemetry: every packet claiming the longest payload, its checksum wrong; the
    # most records 10 MB holds, each a wanted packet to decode; random bytes dense with
    # markers, a packet to frame every few bytes
    "tlog: 35000 packets claiming 255-byte payloads": (hf.tlog_claims, ".tlog", None),
    "tlog: 590 000 16-byte ATTITUDE and HEARTBEAT records": (hf.tlog_tiny_wanted, ".tlog", None),
    "tlog: 10 MB of random bytes, one in eight a marker": (hf.tlog_dense_markers, ".tlog", None),
    # every format's timeline: a mode (and arming) change in every record
    "tlog: 400000 mode changes": (hf.tlog_mode_flood, ".tlog", None),
    "tlog: 120000 parameters changed once each": (hf.tlog_parameter_flood, ".tlog", None),
    "dataflash: 714000 mode changes": (hf.dataflash_mode_flood, ".bin", None),
    "ulog: 400000 mode changes": (hf.ulog_mode_flood, ".ulg", None),
    # CSV: a 10 MB header name, a 10 MB cell
    "csv: a 10 MB column name": (
        lambda p: hf.write(p, b"t,theta,q,delta,theta_r," + b"x" * 10_000_000 + b"\n1,2,3,4,5,6\n"),
        ".csv",
        "csv",
    ),
    "csv: a 10 MB cell": (
        lambda p: hf.write(p, b"t,theta,q,delta,theta_r\n0,1,2,3," + b"9" * 10_000_000 + b"\n"),
        ".csv",
        "csv",
    ),
}


@pytest.mark.slow
@pytest.mark.parametrize("case", list(CASES))
def test_a_hostile_log_is_read_or_refused_within_1_gb_and_10_s_of_cpu(tmp_path, case):
    build, suffix, config = CASES[case]
    log = build(tmp_path / f"hostile{suffix}")
    assert log.stat().st_size <= 10_500_000, "the bound is for inputs up to 10 MB"
    cfg = None
    if config == "bag":
        cfg = hf.write(tmp_path / "bag.toml", hf.BAG_CONFIG)
    elif config == "cdr":
        cfg = hf.cdr_config(tmp_path / "cdr.toml")
    elif config == "csv":
        cfg = hf.config(tmp_path / "csv.toml")
    r = _inspect_limited(tmp_path, log, cfg)
    # killed by a limit: -SIGXCPU (CPU time), -SIGKILL or -SIGSEGV (memory)
    assert r.returncode in (0, 1, 2), f"exit {r.returncode}: {r.stderr[-500:]}"
    assert "Traceback" not in r.stderr and "internal error" not in r.stderr, r.stderr[-1000:]
    assert "MemoryError" not in r.stderr, r.stderr
    if r.returncode == 2:
        lines = r.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith(f"auvid: error: {log}: "), r.stderr
    if "expanding" in case:  # said as what it is, not as the library's failed allocation
        assert r.returncode == 2 and "decompression bomb" in r.stderr, r.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        {log.name, *([cfg.name] if cfg else [])}
    ), "inspect wrote a file"


TLOG = hf.ROOT.parent / "shared" / "data" / "real" / "autopilot" / "ardusub-surface-small.tlog"


@pytest.mark.slow
@pytest.mark.skipif(not TLOG.exists(), reason=f"no real telemetry log at {TLOG} (../shared/data)")
def test_nine_mb_of_valid_telemetry_is_read_within_10_s_of_cpu(tmp_path):
    log = hf.write(tmp_path / "long.tlog", TLOG.read_bytes() * 6)
    r = _inspect_limited(tmp_path, log, None)
    assert r.returncode in (0, 1), f"exit {r.returncode}: {r.stderr[-500:]}"
    counts = {s["name"]: s["count"] for s in json.loads(r.stdout)["sources"]}
    assert counts["ATTITUDE"] == 6 * 5245 and counts["BAD_DATA"] == 6 * 4  # all of it read
