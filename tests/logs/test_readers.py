"""The readers registry: a log is read by the reader its content names, the suffix only a
hint; a file no reader claims is refused in one line naming the formats auvid reads; a new
format (a folder, one that gives its own config) plugs in without changing the contract."""

from __future__ import annotations

import importlib
import pkgutil
import re
import shutil
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from typer.testing import CliRunner

import auvid.logs.readers as registry
from auvid.cli import app
from auvid.config import LogConfig, load_log_config
from auvid.errors import LogError
from auvid.logs import detect_format, read_log, read_raw
from auvid.logs.readers import Claim, Probe, Reader, ReadResult, choose, formats, readers
from auvid.logs.readers.csv import READER as CSV

from ..conftest import REAL_DATA, ROOT

runner = CliRunner()
S = ROOT / "sample_logs"
NOMINAL_CFG = ROOT / "configs" / "vt475-nominal.toml"
READS = (
    "auvid reads MCAP (.mcap), PX4 ULog (.ulg), ArduPilot DataFlash (.bin), ROS 1 bag (.bag), "
    "MAVLink telemetry (.tlog), CSV (.csv) and ROS 2 bag (a folder)"
)


def _one_line_refusal(args: list[str], needle: str) -> None:
    """The CLI's contract for bad input: exit 2, one line on stderr, no traceback."""
    r = runner.invoke(app, args)
    assert r.exit_code == 2, r.output
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("auvid: error: "), r.stderr
    assert needle in lines[0], lines[0]
    assert "Traceback" not in r.output


# --- what no reader claims ----------------------------------------------------------------


@pytest.mark.parametrize("name", ["flight.dat", "flight", "flight.log"])
def test_a_file_no_reader_claims_is_refused_naming_the_formats(tmp_path, name):
    p = tmp_path / name
    p.write_bytes(b"\x00\x01\x02\xff" * 256)
    with pytest.raises(LogError, match="binary content that no reader claims") as e:
        read_log(p, NOMINAL_CFG)
    assert str(e.value).endswith(READS) and "\n" not in str(e.value)
    for command in ("fit", "inspect"):
        _one_line_refusal([command, str(p)], READS)


def test_a_file_named_like_a_format_but_not_it_says_how_that_format_is_told(tmp_path):
    for content, what in ((b"\x00MCAP" * 100, "binary"), (b"just some notes\n", "text")):
        p = tmp_path / "flight.mcap"
        p.write_bytes(content)
        needle = f"named .mcap, but its content ({what}) is not MCAP: an MCAP file starts with"
        with pytest.raises(LogError, match=re.escape(needle)):
            read_log(p)
        _one_line_refusal(["inspect", str(p)], READS)
    p.with_suffix(".csv").write_bytes(b"t,theta\x00,q\n")
    _one_line_refusal(["inspect", str(p.with_suffix(".csv"))], "content (binary) is not CSV")


def test_an_empty_file_is_one_line(tmp_path):
    for name in ("empty.mcap", "empty.csv", "empty"):
        p = tmp_path / name
        p.write_bytes(b"")
        with pytest.raises(LogError, match="the file is empty"):
            read_log(p, NOMINAL_CFG)
        _one_line_refusal(["fit", str(p), "--config", str(NOMINAL_CFG)], "the file is empty")


def test_a_folder_that_is_no_bag_is_refused_naming_the_formats(tmp_path):
    folder = tmp_path / "bag"
    folder.mkdir()
    (folder / "metadata.yaml").write_text("rosbag2_bagfile_information: {}\n")  # no storage
    with pytest.raises(LogError, match=re.escape(f"a folder that no reader claims; {READS}")):
        read_log(folder)
    _one_line_refusal(["inspect", str(folder)], "a folder that no reader claims")
    _one_line_refusal(["fit", str(folder)], READS)


def test_a_missing_path_is_one_line(tmp_path):
    _one_line_refusal(["inspect", str(tmp_path / "nope.mcap")], "no such log file")


# --- content beats the suffix -------------------------------------------------------------


def test_a_csv_named_mcap_is_read_as_csv(tmp_path):
    disguised = shutil.copy(S / "vt475-nominal.csv", tmp_path / "flight.mcap")
    log = read_log(disguised, NOMINAL_CFG)
    plain = read_log(S / "vt475-nominal.csv", NOMINAL_CFG)
    assert log.format == "csv"
    for name in ("theta", "q", "delta", "theta_r"):
        assert np.array_equal(getattr(log, name), getattr(plain, name)), name
    r = runner.invoke(app, ["inspect", str(disguised), "--config", str(NOMINAL_CFG), "--json"])
    assert r.exit_code == 0, r.output
    assert '"format": "csv"' in r.stdout


def test_an_mcap_named_csv_is_read_as_mcap(tmp_path):
    disguised = shutil.copy(S / "vt475-nominal.mcap", tmp_path / "flight.csv")
    log = read_log(disguised)  # its embedded config: no --config needed, as for any MCAP
    plain = read_log(S / "vt475-nominal.mcap")
    assert log.format == "mcap" and log.config_source == "embedded in flight.csv"
    for name in ("theta", "q", "delta", "theta_r"):
        assert np.array_equal(getattr(log, name), getattr(plain, name)), name


def test_real_mcap_logs_are_claimed_by_content_whatever_their_name(tmp_path):
    bags = sorted(REAL_DATA.glob("*.mcap"))
    if not bags:
        pytest.skip(f"no real MCAP logs in {REAL_DATA} (../shared/data/real in this clone)")
    for bag in bags:
        for name in (f"{bag.stem}.csv", bag.stem, f"{bag.stem}.bag"):
            dst = tmp_path / name
            with dst.open("wb") as out, bag.open("rb") as src:
                out.write(src.read(1 << 16))  # the head is what claims it
            assert detect_format(dst) == "mcap", name


def test_text_without_a_format_suffix_is_read_as_csv(tmp_path):
    p = tmp_path / "flight.log"
    p.write_text("time pitch\n")  # white space between columns: possibly CSV, not surely
    assert choose(registry.probe(p)).name == "csv"
    with pytest.raises(LogError, match="no column 't'"):
        read_log(p, NOMINAL_CFG)


def test_a_csv_log_without_a_config_says_what_the_config_maps(tmp_path):
    disguised = shutil.copy(S / "vt475-nominal.csv", tmp_path / "flight.mcap")
    with pytest.raises(LogError, match="a CSV log needs --config .* to map its columns"):
        read_log(disguised)
    raw, cfg, used = read_raw(disguised, None, partial=True)  # inspection lists the columns
    assert cfg is None and used == "none" and "theta" in {s.name for s in raw.sources}


# --- the registry and the contract --------------------------------------------------------


def test_the_registry_lists_each_reader_once():
    found: dict[int, Reader] = {}
    for mod in pkgutil.walk_packages(registry.__path__, f"{registry.__name__}."):
        reader = getattr(importlib.import_module(mod.name), "READER", None)
        if isinstance(reader, Reader):
            found[id(reader)] = reader
    listed = readers()
    assert len(registry.READERS) == len(set(registry.READERS)) == len(listed)
    assert {id(r) for r in listed} == set(found), "a reader module that is not registered"
    names = [r.name for r in listed]
    assert len(set(names)) == len(names)
    assert all(formats().count(r.describe()) == 1 for r in listed), formats()
    assert formats() == READS.removeprefix("auvid reads ")


@given(
    head=st.binary(min_size=1, max_size=600),
    more=st.integers(0, 10),
    suffix=st.sampled_from([".mcap", ".csv", ".ulg", ".bin", ".tlog", ".bag", ""]),
)
def test_claims_never_raise_and_a_choice_is_a_reader_or_one_line(head, more, suffix):
    found = Probe(Path(f"x{suffix}"), head=head, size=len(head) + more)
    for reader in readers():
        assert isinstance(reader.claim(found), Claim)
    try:
        assert choose(found) in readers()
    except LogError as e:
        assert "\n" not in str(e) and str(e).endswith(READS)


class _Magic(Reader):
    """A format with magic bytes, and a suffix that CSV text may share."""

    name = "magic"
    title = "Magic"
    suffixes = (".mag",)
    signature = "a Magic log starts with MAGIC"

    def claim(self, probe: Probe) -> Claim:
        return Claim.MAGIC if probe.head.startswith(b"MAGIC") else Claim.NO

    def read(self, path, config, *, salvage, partial):  # pragma: no cover - never read
        raise AssertionError


def test_the_strongest_claim_wins_and_the_suffix_breaks_ties(tmp_path):
    csv, magic = CSV, _Magic()
    text_with_columns = b"MAGIC,theta,q\n0,1,2\n"  # magic bytes, and a CSV header too
    for order in ((csv, magic), (magic, csv)):
        assert choose(Probe(tmp_path / "a.csv", head=text_with_columns), order) is magic
    # two structural claims (CSV itself, twice): the one the suffix names
    other = type("OtherCsv", (type(csv),), {"name": "csv2", "suffixes": (".mag",)})()
    header = b"t,theta,q\n0,1,2\n"
    assert choose(Probe(tmp_path / "a.mag", head=header), (csv, other)) is other
    assert choose(Probe(tmp_path / "a.csv", head=header), (other, csv)) is csv
    assert choose(Probe(tmp_path / "a.dat", head=header), (other, csv)) is other  # order


class _FolderOfCsv(Reader):
    """A folder format that gives its own config: a folder holding log.csv."""

    name = "csvfolder"
    title = "CSV folder"
    signature = "a CSV folder holds log.csv"
    folders = True
    needs_config = False

    def claim(self, probe: Probe) -> Claim:
        return Claim.MAGIC if "log.csv" in probe.names else Claim.NO

    def read(
        self, path: Path, config: LogConfig | None, *, salvage: bool, partial: bool
    ) -> ReadResult:
        own = config or load_log_config(NOMINAL_CFG)  # as an autopilot's parameters would
        got = CSV.read(path / "log.csv", own, salvage=salvage, partial=partial)
        return ReadResult(replace(got.raw, format=self.name), own, "from the folder")


READER = _FolderOfCsv()  # this module stands for a new reader module in the test below


def test_a_folder_reader_plugs_in_without_changing_the_contract(tmp_path, monkeypatch):
    monkeypatch.setattr(registry, "READERS", (*registry.READERS, __name__))  # one line
    folder = tmp_path / "flight"
    folder.mkdir()
    shutil.copy(S / "vt475-nominal.csv", folder / "log.csv")
    log = read_log(folder)  # no config: the folder gives its own
    assert log.format == "csvfolder" and log.config_source == "from the folder"
    plain = read_log(S / "vt475-nominal.csv", NOMINAL_CFG)
    assert np.array_equal(log.theta, plain.theta)
    # a file is never offered to a folder reader, nor a folder to a file reader
    assert choose(registry.probe(folder / "log.csv")).name == "csv"
    (tmp_path / "empty").mkdir()
    with pytest.raises(LogError, match="a folder that no reader claims; auvid reads .*a folder"):
        read_log(tmp_path / "empty")


def test_reading_a_log_imports_only_the_readers_it_asks():
    """Magic bytes are proof: an MCAP read asks no other reader, so imports no CSV reader
    (nor pandas); a CSV read asks MCAP's light claim only, not its reading modules or the
    mcap library (by module names, not timing: these machines are noisy)."""
    import subprocess
    import sys

    watched = ("auvid.logs.readers.csv", "auvid.logs.readers.mcap.read", "pandas", "mcap")
    code = (
        "import sys; import auvid; auvid.read_log(*sys.argv[1:]); "
        f"print(','.join(m for m in {watched!r} if m in sys.modules))"
    )
    cases = {
        (str(S / "vt475-nominal.mcap"),): "auvid.logs.readers.mcap.read,mcap",
        (str(S / "vt475-nominal.csv"), str(NOMINAL_CFG)): "auvid.logs.readers.csv,pandas",
    }
    for args, imported in cases.items():
        out = subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True)
        assert out.returncode == 0, out.stderr
        assert out.stdout.strip() == imported, args
