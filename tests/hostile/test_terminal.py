"""The terminal: usage errors, a full stdout, SIGTERM, control characters.
Each case asserts the contract of :func:`tests.hostile.support.check_run`."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

from . import hostile_files as hf
from .support import check_run

# --- the terminal -------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "args",
    [
        ["fit", "--bogus"],
        ["fit"],
        ["design", "--f0-hz"],
        ["batch", "--jobs", "1.5", "x"],
        ["nosuch"],
        ["simulate", "m.json"],
        ["analyze", "nosuch"],
        ["fit", "a", "b"],
    ],
)
def test_usage_errors_are_one_line_not_boxes(env, args):
    r = check_run(env.root, args)
    assert "╭" not in r.output and "Usage:" not in r.output


def test_stdout_on_a_full_device_is_one_line_after_the_report_is_written(env):
    import subprocess
    import sys

    if not Path("/dev/full").exists():
        pytest.skip("no /dev/full here")
    with open("/dev/full", "w") as full:
        r = subprocess.run(
            [sys.executable, "-m", "auvid", "design", str(env.model), "--out", "d.json", "--json"],
            stdout=full,
            stderr=subprocess.PIPE,
            text=True,
            cwd=env.root,
        )
    assert r.returncode == 2 and "Traceback" not in r.stderr, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and "No space left" in r.stderr
    assert json.loads(env.p("d.json").read_text())["schema"] == "auvid.design/1"


def test_sigterm_during_a_write_removes_the_temporary_file(env):
    """CI cancelling a job: the handler removes what is being written and exits 143."""
    import os
    import signal

    from auvid.output import command, install_signal_cleanup, write_atomic

    old = signal.getsignal(signal.SIGTERM)
    install_signal_cleanup()
    seen = []

    def write(f):
        f.write(b"x" * 2**20)
        f.flush()
        seen.extend(p for p in os.listdir(env.root) if p.endswith(".auvid-tmp"))
        os.kill(os.getpid(), signal.SIGTERM)
        f.write(b"never")

    try:
        with pytest.raises(SystemExit) as e, command():
            write_atomic(env.p("big.mcap"), write)
    finally:
        signal.signal(signal.SIGTERM, old)
    assert e.value.code == 143 and seen
    assert not [p for p in os.listdir(env.root) if p.endswith(".auvid-tmp")]
    assert not env.p("big.mcap").exists()


def test_sigterm_to_a_running_simulate_leaves_nothing(env):
    """The same from outside: a real process, terminated while it writes a long log."""
    import subprocess
    import sys
    import time

    p = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "auvid",
            "simulate",
            str(env.model),
            "--out",
            "long.mcap",
            "--duration-s",
            "4000",
            "--log-rate-hz",
            "50",
        ],
        cwd=env.root,
        stderr=subprocess.PIPE,
        text=True,
    )
    seen = False
    deadline = time.monotonic() + 300  # a bound for a stuck process, not a timing claim
    while time.monotonic() < deadline and p.poll() is None and not seen:
        seen = any(n.endswith(".auvid-tmp") for n in os.listdir(env.root))
        time.sleep(0.02)
    p.terminate()
    _, err = p.communicate(timeout=120)
    assert seen, f"the log was never being written: {err}"
    assert p.returncode == 128 + 15 and "Traceback" not in err, err
    assert not [n for n in os.listdir(env.root) if n.endswith(".auvid-tmp")]
    assert not env.p("long.mcap").exists()


# --- found by an attacker's pass --------------------------------------------------------


def test_control_characters_in_a_header_reach_the_terminal_escaped(env):
    text = env.csv.read_text().replace("theta_r", "\x1b[2Jtheta_r", 1)
    hf.write(env.p("esc.csv"), text)
    r = check_run(env.root, ["inspect", "esc.csv", "--config", env.cfg], codes=(1,))
    assert "\x1b[2J" not in r.output and "\\x1b[2J" in r.output
