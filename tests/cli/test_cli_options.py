"""The command line's flags: one name for each meaning across commands, units in the names,
old spellings kept as hidden aliases, usage lines as a user reads them, thin commands."""

from __future__ import annotations

import inspect
import json
import re

import pytest
import typer.main
from typer.testing import CliRunner

import auvid
from auvid.cli import app
from auvid.cli.options import HIDDEN_ALIASES
from auvid.errors import AuvidError

from ..conftest import sample_copy

runner = CliRunner()
MODEL = str(sample_copy("vt475-nominal.model.json"))  # design writes beside it

# Flags whose help differs by command, and why (every other shared flag has one help up to
# its "Default:", which may name where that command takes the default from).
PER_COMMAND_HELP = {
    "--out": "what a command writes differs: a fit or design report, a log, a folder",
    "--seed": "what is drawn differs: the profile and noise of a log, the robustness models",
    "--min-phase-margin-deg": "design's threshold for recommending a set, batch's gate on it",
    "--force": "what it goes past differs: design on a fit flagged untrustworthy, fit flying "
    "time without pitch excitation",
}
# A value's unit, as a flag's metavar names it, and the suffix the flag's name ends with.
UNITS = {"HZ": "-hz", "DEG": "-deg", "S": "-s", "DB": "-db", "DEG_S": "-deg-s"}


def _commands():
    """(path, click command) of every command and subcommand."""
    out = []

    def walk(c, path):
        if hasattr(c, "commands"):
            for name, sub in c.commands.items():
                walk(sub, (*path, name))
        else:
            out.append((path, c))

    walk(typer.main.get_command(app), ())
    return out


def _options():
    """(command path, option) of every option but --help."""
    return [
        (path, p)
        for path, c in _commands()
        for p in c.params
        if p.param_type_name == "option" and p.name != "help"
    ]


def _meaning(help_text: str) -> str:
    return help_text.split(" Default:")[0]


def test_one_flag_means_one_setting_and_one_setting_has_one_flag():
    """Across commands, a flag sets the same parameter (named as the library names the
    setting), and a setting is spelt by the same flag, with the same metavar."""
    by_flag: dict[str, set[tuple[str, str | None]]] = {}
    by_name: dict[str, set[str]] = {}
    for _, p in _options():
        # what --out writes differs, a file or a folder (PER_COMMAND_HELP)
        metavar = p.metavar if p.opts[0] not in PER_COMMAND_HELP else None
        by_flag.setdefault(p.opts[0], set()).add((p.name, metavar))
        by_name.setdefault(p.name, set()).add(p.opts[0])
    assert {f: s for f, s in by_flag.items() if len(s) > 1} == {}
    assert {n: s for n, s in by_name.items() if len(s) > 1} == {}


def test_a_shared_flag_has_one_help_wherever_it_appears():
    helps: dict[str, dict[str, list[str]]] = {}
    for path, p in _options():
        helps.setdefault(p.opts[0], {}).setdefault(_meaning(p.help or ""), []).append(
            " ".join(path)
        )
    differing = {f: h for f, h in helps.items() if len(h) > 1 and f not in PER_COMMAND_HELP}
    assert differing == {}
    shared = {f for f, h in helps.items() if sum(len(v) for v in h.values()) > 1}
    assert set(PER_COMMAND_HELP) <= shared
    # the names the issue asked for stand on several commands, one help each
    assert {"--json", "--quiet", "--config", "--salvage", "--plots", "--f0-hz"} <= shared
    assert {"--fin-limit-deg", "--damping", "--safety", "--out"} <= shared


def test_every_flag_with_a_unit_carries_it_in_its_name():
    """--rate-hz, --fin-limit-deg, --delay-s, --min-gain-margin-db; so does the parameter
    (the library's name for the setting)."""
    for path, p in _options():
        unit = (p.metavar or "").split("|")[0]
        if unit in UNITS:
            assert p.opts[0].endswith(UNITS[unit]), (path, p.opts[0])
            assert p.name.endswith(UNITS[unit].replace("-", "_")), (path, p.name)


def test_rate_hz_is_the_controllers_rate_and_log_rate_hz_the_logs():
    flags = {(path, p.opts[0]): p for path, p in _options()}
    design_rate = flags[(("design",), "--rate-hz")]
    log_rate = flags[(("simulate",), "--log-rate-hz")]
    assert design_rate.name == "control_rate_hz" and "controller" in design_rate.help
    assert log_rate.name == "log_rate_hz" and "log is written" in log_rate.help
    assert not any(flag == "--rate-hz" for (path, flag) in flags if path == ("simulate",))


def test_every_hidden_alias_is_declared_after_its_new_name_and_not_shown():
    declared: dict[str, str] = {}
    for _, p in _options():
        for old in (*p.opts[1:], *p.secondary_opts):
            if old.startswith("--"):
                declared[old] = p.opts[0]
    assert declared == HIDDEN_ALIASES
    for path, c in _commands():
        out = runner.invoke(app, [*path, "--help"]).output
        options = out.split("\nOptions:\n")[1]
        for p in (p for p in c.params if p.param_type_name == "option"):
            for old in (*p.opts[1:], *p.secondary_opts):
                if old.startswith("--"):
                    assert not re.search(rf"^ *{re.escape(old)}(?![\w-])", options, re.M), old
            if p.name != "help":
                assert re.search(rf"^  (-\w, )?{re.escape(p.opts[0])}(?![\w-])", options, re.M), p


ALIASED = [
    (("simulate",), old, new)
    for old, new in HIDDEN_ALIASES.items()
    if new in ("--fin-limit-deg", "--log-rate-hz", "--amplitude-deg", "--period-s")
    or new in ("--duration-s", "--trim-deg", "--noise-deg")
] + [
    (("design",), "--f0", "--f0-hz"),
    (("batch",), "--f0", "--f0-hz"),
    (("design",), "--min-phase-margin", "--min-phase-margin-deg"),
    (("batch",), "--min-phase-margin", "--min-phase-margin-deg"),
    (("design",), "--min-gain-margin", "--min-gain-margin-db"),
]
VALUES = {"--noise": "0.1,0.2,0.3", "--noise-deg": "0.1,0.2,0.3"}


@pytest.mark.parametrize(("path", "old", "new"), ALIASED)
def test_an_old_spelling_sets_what_the_new_one_sets(path, old, new):
    cmd = dict(_commands())[path]
    value = VALUES.get(new, "12.5")

    def parsed(*args):
        ctx = cmd.make_context(" ".join(path), ["x.json", *args], resilient_parsing=True)
        return ctx.params

    assert parsed(old, value) == parsed(new, value) != parsed()
    assert parsed(f"{old}={value}") == parsed(new, value)


def test_batch_plots_is_kept_beside_no_plots():
    cmd = dict(_commands())[("batch",)]
    args = ["m.toml"]
    ctx = cmd.make_context("batch", [*args, "--plots"], resilient_parsing=True)
    assert ctx.params["no_plots"] is False
    ctx = cmd.make_context("batch", [*args, "--no-plots"], resilient_parsing=True)
    assert ctx.params["no_plots"] is True


def test_simulate_with_the_old_spellings_writes_the_same_log(tmp_path):
    old = ["--rate", "20", "--duration", "30", "--period", "6", "--amplitude", "8"]
    old += ["--trim", "1", "--noise", "0.1,0.2,0.3", "--fin-limit", "25"]
    new = ["--log-rate-hz", "20", "--duration-s", "30", "--period-s", "6", "--amplitude-deg"]
    new += ["8", "--trim-deg", "1", "--noise-deg", "0.1,0.2,0.3", "--fin-limit-deg", "25"]
    logs = []
    for name, flags in (("old.csv", old), ("new.csv", new)):
        r = runner.invoke(app, ["simulate", MODEL, "--out", str(tmp_path / name), *flags])
        assert r.exit_code == 0, r.output
        assert "601 samples at 20 Hz" in r.stdout and "fin_limit_deg = 25" in r.stderr
        logs.append((tmp_path / name).read_bytes())
    assert logs[0] == logs[1]


def test_design_with_the_old_spellings_gives_the_same_report():
    def report(*flags):
        r = runner.invoke(app, ["design", MODEL, "--json", "--rate-hz", "50", *flags])
        assert r.exit_code == 0, r.output
        d = json.loads(r.stdout)
        d.pop("timing", None)
        return d

    old = report("--f0", "0.4", "--min-phase-margin", "30", "--min-gain-margin", "4")
    new = report("--f0-hz", "0.4", "--min-phase-margin-deg", "30", "--min-gain-margin-db", "4")
    assert old == new
    assert new != report()  # the flags took effect


@pytest.mark.parametrize(
    ("args", "line"),
    [
        (["--fin-limit", "500"], "--fin-limit 500: a fin limit must be"),
        (["--fin-limit-deg", "500"], "--fin-limit-deg 500: a fin limit must be"),
        (["--rate", "abc"], "Invalid value for '--rate'"),
        (["--log-rate-hz", "abc"], "Invalid value for '--log-rate-hz'"),
        (["--duration", "3", "--rate", "1"], "--duration 3 --rate 1: a log of 4 samples"),
    ],
)
def test_a_message_names_the_flag_as_the_user_typed_it(args, line, tmp_path):
    r = runner.invoke(app, ["simulate", MODEL, "--out", str(tmp_path / "s.csv"), *args])
    assert r.exit_code == 2 and line in r.stderr, r.stderr
    assert not (tmp_path / "s.csv").exists()


def test_a_mistyped_flag_is_offered_the_new_name_only():
    r = runner.invoke(app, ["simulate", MODEL, "--out", "s.csv", "--fin-limt", "3"])
    assert r.exit_code == 2 and "--fin-limit-deg" in r.stderr
    assert "--fin-limit," not in r.stderr and "--fin-limit)" not in r.stderr


@pytest.mark.parametrize(
    ("path", "usage"),
    [
        (("inspect",), "Usage: auvid inspect [OPTIONS] LOG"),
        (("fit",), "Usage: auvid fit [OPTIONS] LOG"),
        (("design",), "Usage: auvid design [OPTIONS] [MODEL]"),
        (("batch",), "Usage: auvid batch [OPTIONS] CONFIGS..."),
        (("report",), "Usage: auvid report [OPTIONS] REPORT [DESIGN]..."),
        (("simulate",), "Usage: auvid simulate [OPTIONS] MODEL"),
        (("analyze", "stability"), "Usage: auvid analyze stability [OPTIONS] VEHICLE"),
    ],
)
def test_usage_lines_read_as_a_user_expects(path, usage):
    out = runner.invoke(app, [*path, "--help"]).output
    assert out.splitlines()[0] == usage
    assert "{" not in out.splitlines()[0]
    assert not re.search(r"<(path|list\[\w+\])>", out), out


def test_every_command_function_is_at_most_60_lines():
    """Parse, call one library function, print: the work stands in the library."""
    for path, c in _commands():
        fn = inspect.unwrap(c.callback)
        lines, _ = inspect.getsourcelines(fn)
        start = next(i for i, ln in enumerate(lines) if ln.lstrip().startswith("def "))
        assert len(lines) - start <= 60, (path, len(lines) - start)


# --- the API and the command line refuse by the same rule ----------------------------------


@pytest.mark.parametrize(
    ("keywords", "flags", "api", "cli"),
    [
        ({"kp": 0.0}, ["--kp", "0"], "kp = 0, ki = 0: ", "--kp 0 --ki 0: "),
        ({"delay_samples": 30}, ["--digital", "30"], "delay_samples = 30: ", "--digital 30: "),
        (
            {"duration_s": 3.0, "log_rate_hz": 1.0},
            ["--duration-s", "3", "--log-rate-hz", "1"],
            "duration_s = 3, log_rate_hz = 1: ",
            "--duration-s 3 --log-rate-hz 1: ",
        ),
        ({"log_rate_hz": 0.0}, ["--log-rate-hz", "0"], "log_rate_hz = 0: ", "--log-rate-hz 0: "),
        ({"order": 4}, ["--order", "4"], "order = 4: ", "--order 4: "),
        ({"trim_deg": 80.0}, ["--trim-deg", "80"], "trim_deg = 80: ", "--trim-deg 80: "),
    ],
)
def test_simulate_refuses_in_python_naming_the_keyword_and_on_the_command_line_the_flag(
    keywords, flags, api, cli, tmp_path
):
    with pytest.raises(AuvidError) as e:
        auvid.simulate_log(MODEL, tmp_path / "a.csv", **keywords)
    assert str(e.value).startswith(api), str(e.value)
    reason = str(e.value)[len(api) :]
    r = runner.invoke(app, ["simulate", MODEL, "--out", str(tmp_path / "b.csv"), *flags])
    assert r.exit_code == 2
    assert r.stderr.strip() == f"auvid: error: {cli}{reason}"
    assert list(tmp_path.iterdir()) == []


def test_simulate_log_writes_what_the_command_writes(tmp_path):
    s = auvid.simulate_log(MODEL, tmp_path / "a.csv", duration_s=30, seed=3, profile="3211")
    r = runner.invoke(
        app,
        ["simulate", MODEL, "--out", str(tmp_path / "b.csv"), "--duration-s", "30", "--seed", "3"]
        + ["--profile", "3211"],
    )
    assert r.exit_code == 0, r.output
    assert s.path.read_bytes() == (tmp_path / "b.csv").read_bytes()
    assert s.log.t.size == 1501 and s.controller == {"kp": -2.0, "kd": -1.0, "ki": 0.0}


def test_shell_completion_installs_and_completes_commands_and_flags(tmp_path):
    """Completion was off (add_completion=False): --install-completion was no option."""
    import os
    import subprocess
    import sys

    env = {**os.environ, "HOME": str(tmp_path)}

    def auvid(*args: str, **extra: str) -> subprocess.CompletedProcess[str]:
        return subprocess.run(
            [sys.executable, "-m", "auvid", *args],
            capture_output=True,
            text=True,
            env={**env, **extra},
            timeout=120,
            check=False,
        )

    # as a user runs it, from their shell: typer finds the shell among the command's
    # parents (a run from a detached job, with no shell above it, could not tell which)
    r = subprocess.run(
        ["bash", "-c", '"$0" -m auvid --install-completion; exit $?', sys.executable],
        capture_output=True,
        text=True,
        env=env,
        timeout=120,
        check=False,
    )
    assert r.returncode == 0, r.stdout + r.stderr
    script = (tmp_path / ".bash_completions" / "auvid.sh").read_text()
    assert "_AUVID_COMPLETE=complete_bash" in script
    assert "auvid.sh" in (tmp_path / ".bashrc").read_text()
    words = {"_AUVID_COMPLETE": "complete_bash", "COMP_CWORD": "1", "COMP_WORDS": "auvid fi"}
    assert auvid(**words).stdout.split() == ["fit"]
    words.update(COMP_CWORD="2", COMP_WORDS="auvid fit --sal")
    assert auvid(**words).stdout.split() == ["--salvage"]
