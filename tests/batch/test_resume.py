"""auvid batch --resume after a batch was killed (SIGKILL): only the configurations it had
not finished run again, the summary is the uninterrupted run's, and a kept result that is
partial, corrupt or of changed inputs is redone, never trusted."""

from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from ..conftest import ROOT

NAMES = ("a", "b", "c")


@pytest.fixture
def batch_dir(tmp_path):
    """Three configurations of 30 s of the nominal sample (its steps), one log each."""
    rows = (ROOT / "sample_logs" / "vt475-nominal.csv").read_text().splitlines()[:1501]
    manifest = ""
    for name in NAMES:
        (tmp_path / f"{name}.csv").write_text("\n".join(rows) + "\n")
        manifest += f'[[configuration]]\nname = "{name}"\nlogs = ["{name}.csv"]\n'
        manifest += 'config = "c.toml"\n'
    (tmp_path / "c.toml").write_text(
        '[signals]\nunit = "deg"\n[controller]\nkp = -1.0\nkd = -0.5\n'
    )
    # the fin gate is not what this tests: the manifest skips it (the gains need 68 deg)
    (tmp_path / "m.toml").write_text('[gates]\nfin_check = "skip"\n' + manifest)
    return tmp_path


def _batch(d, out, *extra):
    return subprocess.run(
        [sys.executable, "-m", "auvid", "batch", "m.toml", "--out", out, "--jobs", "1"]
        + ["--no-plots", *extra],
        cwd=d,
        capture_output=True,
        text=True,
        timeout=600,
        check=False,
    )


def _summary(path):
    """summary.json without its timings (they differ from run to run)."""

    def strip(x):
        if isinstance(x, dict):
            return {k: strip(v) for k, v in x.items() if k != "seconds"}
        if isinstance(x, list):
            return [strip(v) for v in x]
        return x

    return strip(json.loads(path.read_text()))


def _kept(r):
    return sorted(ln.split(":")[0].strip() for ln in r.stderr.splitlines() if "kept from" in ln)


@pytest.mark.slow
def test_resume_after_a_kill_redoes_only_the_unfinished_and_trusts_no_damaged_entry(batch_dir):
    d = batch_dir
    cache = d / "out" / ".auvid-cache"
    args = [sys.executable, "-m", "auvid", "batch", "m.toml", "--out", "out", "--jobs", "1"]
    p = subprocess.Popen(
        [*args, "--no-plots"],
        cwd=d,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    try:
        deadline = time.monotonic() + 300  # a bound for a hung run, not a timed assertion
        while not (cache / "a.pickle").exists() and p.poll() is None:
            assert time.monotonic() < deadline, "the first configuration never finished"
            time.sleep(0.05)
    finally:
        os.killpg(p.pid, signal.SIGKILL)  # the whole batch, workers and all, as the OOM killer
        p.wait()
    assert not (d / "out" / "summary.json").exists(), "the batch finished before the kill"
    finished = sorted(f.stem for f in cache.glob("*.pickle"))
    assert finished and finished != list(NAMES)

    r = _batch(d, "out", "--resume")
    assert r.returncode == 0, r.stderr
    assert _kept(r) == finished, r.stderr  # kept: those that had finished; run: the others
    assert f"resumed: {len(finished)} of 3 configurations" in r.stdout
    whole = _batch(d, "whole")
    assert whole.returncode == 0, whole.stderr
    assert _summary(d / "out" / "summary.json") == _summary(d / "whole" / "summary.json")

    # a partial entry, a corrupt one (its checksum catches it) and a changed log: redone
    entry = (cache / "a.pickle").read_bytes()
    (cache / "a.pickle").write_bytes(entry[: len(entry) // 2])
    entry = bytearray((cache / "b.pickle").read_bytes())
    entry[-100] ^= 0xFF
    (cache / "b.pickle").write_bytes(bytes(entry))
    with (d / "c.csv").open("a") as f:
        f.write(",".join(["30.0200", "0", "0", "0", "0"]) + "\n")
    r = _batch(d, "out", "--resume")
    assert r.returncode == 0, r.stderr
    assert _kept(r) == [] and "resumed:" not in r.stdout, r.stderr
    r = _batch(d, "out", "--resume")  # now every entry is whole again: all kept
    assert _kept(r) == list(NAMES) and "resumed: 3 of 3" in r.stdout, r.stderr


def test_the_key_of_a_result_changes_with_everything_that_decides_it(batch_dir, monkeypatch):
    import auvid
    from auvid.batch.cache import job_key
    from auvid.config.manifest import with_overrides

    d = batch_dir
    manifest = auvid.load_manifest(d / "m.toml")
    job = manifest.jobs[0]
    key = job_key(job, plots=False)
    assert job_key(job, plots=False) == key  # the same inputs: the same key
    assert job_key(job, plots=True) != key
    assert job_key(with_overrides(manifest, {"f0_hz": 0.4}, {}).jobs[0], False) != key
    assert job_key(with_overrides(manifest, {}, {"max_delta": 0.1}).jobs[0], False) != key
    (d / "c.toml").write_text((d / "c.toml").read_text().replace("-0.5", "-0.6"))
    assert job_key(job, plots=False) != key
    (d / "c.toml").write_text((d / "c.toml").read_text().replace("-0.6", "-0.5"))
    assert job_key(job, plots=False) == key
    monkeypatch.setattr(auvid, "__version__", "0.0.0-other")
    assert job_key(job, plots=False) != key


def _alive(pid: int) -> bool:
    """Whether ``pid`` still runs (a zombie, dead but not yet reaped, does not)."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"
    except FileNotFoundError:
        return False


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_a_killed_batch_leaves_no_worker_running(batch_dir):
    """The batch process alone SIGKILLed (not its process group) while a worker fits: the
    worker ends with it rather than fitting on for no one."""
    p = subprocess.Popen(
        [sys.executable, "-m", "auvid", "batch", "m.toml", "--out", "out", "--jobs", "1"]
        + ["--no-plots"],
        cwd=batch_dir,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    children: list[int] = []
    try:
        deadline = time.monotonic() + 120  # bounds for a hung run, not timed assertions
        while not children:
            assert p.poll() is None and time.monotonic() < deadline, "no worker started"
            with open(f"/proc/{p.pid}/task/{p.pid}/children") as f:
                children = [int(c) for c in f.read().split()]
            time.sleep(0.02)
        os.kill(p.pid, signal.SIGKILL)
        p.wait()
        deadline = time.monotonic() + 30
        while any(_alive(c) for c in children) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert not [c for c in children if _alive(c)], "a worker outlived its batch"
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(p.pid, signal.SIGKILL)


def test_a_planted_cache_entry_is_never_unpickled(batch_dir, tmp_path):
    """An entry in --out/.auvid-cache with the right key and a checksum of its own, but
    written without this user's secret, is redone: its pickle never runs."""
    import pickle

    import auvid
    from auvid.batch.cache import _MAGIC, _entry, job_key, load_entry

    marker = tmp_path / "ran.txt"

    class Planted:
        def __reduce__(self):
            return (Path.touch, (marker,))

    manifest = auvid.load_manifest(batch_dir / "m.toml")
    job = manifest.jobs[0]
    key = job_key(job, plots=False)
    folder = batch_dir / "out" / ".auvid-cache"
    folder.mkdir(parents=True)
    payload = pickle.dumps((key, Planted()))
    import hashlib

    forged = hashlib.sha256(payload).hexdigest().encode()
    _entry(folder, job).write_bytes(_MAGIC + key.encode() + b"\n" + forged + b"\n" + payload)
    assert load_entry(folder, job, key) is None
    assert not marker.exists()
