"""Reader speed and memory on one-hour autopilot logs (`make bench`): a PX4 ULog and an
ArduPilot DataFlash log at the autopilots' default logging rates (the attitude messages at
50 and 25 Hz, other topics making up 50 kB/s for PX4 and 30 kB/s for ArduPilot), written
by auvid.logs.writers_autopilot, then read as inspect (every source listed) and as fit (the
mapped signals) in a fresh process each, for the time and peak memory. The real logs in
../shared/data/real/autopilot are timed too, where present.

A ULog is read twice in each mode: by auvid's own reader (auvid.logs.readers.ulog.scan)
and, for the comparison, by pyulog in-process as auvid read it before (``pyulog`` rows).
The real telemetry log, six times over (9 MB), is read by auvid's numpy decoder
(auvid.logs.readers.tlog.packets) and parsed by pymavlink's ``mavmmaplog`` message by
message as auvid read it before (the ``pymavlink`` row: the parse alone, no signals). The
last lines give the speed-ups, each from the same run.

Targets (issue: the logs users have): inspect <= 10 s, the fit's read well under 20 s, peak
memory <= 1 GB for a one-hour log.
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
REAL = ROOT.parent / "shared" / "data" / "real" / "autopilot"

CHILD = """
import json, sys, time
from pathlib import Path
from auvid.logs import read_raw
if sys.argv[3] == "pyulog":  # the reader auvid had before: pyulog, in-process
    from auvid.logs.readers.ulog import read
    read._parse = lambda path, topics, salvage: read.parse_pyulog(path, topics)
t = time.perf_counter()
if sys.argv[3] == "pymavlink":  # the parse auvid's telemetry reader had before
    from pymavlink import mavutil
    mavutil.set_dialect("ardupilotmega")
    log = mavutil.mavmmaplog(sys.argv[1])
    while log.recv_match() is not None:
        pass
else:
    raw, cfg, _ = read_raw(Path(sys.argv[1]), None, partial=sys.argv[2] == "inspect")
dt = time.perf_counter() - t
hwm = [l for l in open("/proc/self/status") if l.startswith("VmHWM")][0].split()[1]
print(json.dumps({"s": dt, "rss_mb": int(hwm) / 1024}))
"""

# the readers each format is timed by: auvid's, and what auvid read it by before
COMPARED = {".ulg": ("auvid", "pyulog"), ".tlog": ("auvid", "pymavlink")}


def measure(path: Path, mode: str, reader: str = "auvid") -> dict:
    out = subprocess.run(
        [sys.executable, "-c", CHILD, str(path), mode, reader], capture_output=True, text=True
    )
    if out.returncode:
        return {
            "s": float("nan"),
            "rss_mb": float("nan"),
            "size_mb": 0,
            "mb_s": float("nan"),
            "error": out.stderr.strip().splitlines()[-1],
        }
    res = json.loads(out.stdout)
    size = path.stat().st_size / 1e6
    res.update(size_mb=size, mb_s=size / res["s"])
    return res


def one_hour_logs(d: Path) -> dict[str, Path]:
    from auvid.logs.writers_autopilot import write_dataflash, write_ulog
    from auvid.synth import simulate_flight

    sys.path.insert(0, str(ROOT / "sample_logs"))
    from make_sample_logs import ARDUSUB, PX4_UUV

    hour = 3600.0
    uuv = simulate_flight("px4-uuv", PX4_UUV, duration_s=hour, rate_hz=50.0, modes=((0.0, 3),))
    sub = simulate_flight(
        "ardupilot",
        ARDUSUB,
        duration_s=hour,
        rate_hz=25.0,
        modes=((0.0, 0),),
        firmware="ArduSub V4.5.1 (bench)",
    )
    return {
        "one-hour ULog": write_ulog(d / "hour.ulg", uuv, filler_bytes_per_s=50_000),
        "one-hour DataFlash": write_dataflash(d / "hour.bin", sub, filler_bytes_per_s=30_000),
    }


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        logs = one_hour_logs(Path(tmp))
        if REAL.is_dir():
            for p in sorted(REAL.iterdir()):
                if p.suffix in (".ulg", ".bin", ".tlog"):
                    logs[f"real {p.name}"] = p
            tlog = REAL / "ardusub-surface-small.tlog"
            if tlog.exists():
                logs["real .tlog x 6 (9 MB)"] = Path(tmp) / "long.tlog"
                logs["real .tlog x 6 (9 MB)"].write_bytes(tlog.read_bytes() * 6)
        speedups = []
        for name, path in logs.items():
            for mode in ("inspect", "fit"):
                if mode == "fit" and path.name == "long.tlog":
                    continue  # its fit is refused (no elevator servo): inspect reads it all
                got = {}
                for reader in COMPARED.get(path.suffix, ("auvid",)):
                    if reader == "pymavlink" and path.name != "long.tlog":
                        continue
                    r = got[reader] = measure(path, mode, reader)
                    label = f"{mode} ({reader})" if reader != "auvid" else mode
                    if "error" in r:
                        print(f"{name:38s} {label:16s} refused: {r['error'][:90]}")
                        continue
                    print(
                        f"{name:38s} {label:16s} {r['size_mb']:7.1f} MB  {r['s']:6.2f} s  "
                        f"{r['mb_s']:6.1f} MB/s  peak {r['rss_mb']:6.0f} MB"
                    )
                if len(got) == 2 and not any("error" in r for r in got.values()):
                    other = next(k for k in got if k != "auvid")
                    speedups.append((name, mode, other, got[other]["s"] / got["auvid"]["s"]))
        for name, mode, other, x in speedups:
            what = {"pyulog": "ULog reader", "pymavlink": "telemetry reader"}[other]
            print(f"{name:38s} {mode:8s} auvid's {what} {x:5.1f}x {other}'s parse")


if __name__ == "__main__":
    main()
