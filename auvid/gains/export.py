"""The recommended gains as an autopilot loads them: a ROS 2 parameter file, PX4 or ArduPilot
parameters, auvid's own ``[controller]`` table (TOML), or JSON.

A fit flown under an autopilot's law (:mod:`auvid.control`: ardupilot, px4-mc, px4-uuv)
exports that law with the set's gains mapped onto its two outer gains and every other
parameter as it flew, in the autopilot's own names, units and types: ``ardupilot`` as a
Mission Planner ``NAME,VALUE`` file (``.param``) or a QGroundControl file (``.params``);
``px4`` as a QGroundControl ``.params`` (MC_* for px4-mc, UUV_* for px4-uuv). The fin per
command comes from the law, as the fit flew it.

auvid's law is delta = -(Kp (theta - theta_r) + Kd q + Ki int(theta - theta_r) dt), delta in
the sign of the logged fin (for a conventional vehicle B31 < 0: a positive delta pitches the
nose down), theta positive nose up, q = d theta / dt.

PX4's UUV attitude controller (``src/modules/uuv_att_control/uuv_att_control.cpp``,
``control_attitude_geo``) computes, per axis,

    e_R = vee((R_sp^T R - R^T R_sp) / 2),   pitch_u = -UUV_PITCH_P e_R[pitch]
                                                      - UUV_PITCH_D (omega_y - pitch rate sp)

and constrains pitch_u to [-1, 1] (``constrain_actuator_commands``); the vee map takes the
pitch error as e_R(0, 2). For a pure pitch motion (R = R_y(theta), R_sp = R_y(theta_sp), in
PX4's body frame FRD, nose up positive) that is e_R_pitch = sin(theta - theta_sp), and
omega_y = q. pitch_u is a normalised torque, positive nose up; the mixer turns it into fin.
With s the fin deflection (rad, in auvid's delta sign) that pitch_u = 1 gives, delta =
s pitch_u, and matching the two laws for small errors gives

    UUV_PITCH_P = Kp / s,   UUV_PITCH_D = Kd / s,   s = |fin per unit command| sign(B31)

(a nose-up torque needs a fin of the sign of B31). Both come out positive for a
conventional vehicle, as PX4's defaults (4.0, 2.0) are. PX4's controller has no integral
term. Its parameters are float32 (``PARAM_DEFINE_FLOAT``); a ``.params`` file as QGroundControl
saves and loads it is tab-separated ``vehicle-id component-id name value type`` with type 9
(MAV_PARAM_TYPE_REAL32).
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from auvid.control.law import Law
from auvid.control.pid import PID
from auvid.errors import DesignError, checked_init, checked_keywords
from auvid.numeric import plain_fields

__all__ = [
    "FORMATS",
    "SUFFIXES",
    "ExportOptions",
    "Exported",
    "check_format",
    "export_format",
    "check_exportable",
    "px4_parameters",
    "check_fin_sign",
    "parameter_file",
    "export_gains",
]

FORMATS = ("ros2", "px4", "ardupilot", "toml", "json")
# The file suffixes that say a format (the one a file of that format is named with first),
# and the suffixes each format's files may have.
SUFFIXES = {
    ".yaml": "ros2",
    ".yml": "ros2",
    ".params": "px4",
    ".param": "ardupilot",
    ".toml": "toml",
    ".json": "json",
}
AGREES = {"ardupilot": (".param", ".params")}
# MAVLink parameter types (the last column of a QGroundControl file)
MAV_PARAM_TYPE_INT16, MAV_PARAM_TYPE_INT32 = 4, 6
INTEGER_PARAMS = {"SCHED_LOOP_RATE": MAV_PARAM_TYPE_INT16, "IMU_GYRO_RATEMAX": MAV_PARAM_TYPE_INT32}
LAW = "delta = -(Kp (theta - theta_r) + Kd q + Ki int(theta - theta_r) dt)"
MAV_PARAM_TYPE_REAL32 = 9


@checked_init
@dataclass(frozen=True)
class ExportOptions:
    """``fin_per_command_deg``: the fin (deg, signed, in the logged fin's sign) at PX4's
    pitch_u = +1, for a PX4 export of a fit flown under auvid's own PID (an autopilot's law
    carries its own); ``ros2_node`` and ``ros2_names`` (Kp, Kd, Ki): where the ROS 2 file
    puts them; ``vehicle_id``/``component_id``: the MAVLink ids in a QGroundControl file;
    ``layout``: "mission-planner" (``NAME,VALUE``) or "qgc" for an ArduPilot file."""

    fin_per_command_deg: float | None = None
    ros2_node: str = "pitch_controller"
    ros2_names: tuple[str, str, str] = ("kp", "kd", "ki")
    vehicle_id: int = 1
    component_id: int = 1
    layout: str = "mission-planner"

    def __post_init__(self) -> None:
        plain_fields(self)  # numpy's numbers as Python's
        f = self.fin_per_command_deg
        if f is not None:
            from auvid.bounds import check

            if isinstance(f, bool) or not isinstance(f, int | float) or f == 0:
                raise DesignError.bad_value(
                    "fin_per_command_deg", f, "give the fin (deg, signed) at command +1, not 0"
                )
            check("fin_per_command_deg", abs(f), param="fin_per_command_deg", error=DesignError)
        # names land unquoted in YAML: only what ROS 2 itself takes, so that the file parses
        # and reads back as the gains
        if not _name(self.ros2_node, ROS2_NODE):
            raise DesignError.bad_value(
                "ros2_node",
                self.ros2_node,
                "a ROS 2 node name: letters, digits and _, not starting with a digit (a "
                "namespace may lead with /), not a YAML word such as true or null",
            )
        names = tuple(self.ros2_names)
        if len(names) != 3 or not all(_name(n, ROS2_PARAM) for n in names):
            raise DesignError.bad_value(
                "ros2_names",
                ",".join(map(str, names)),
                "three ROS 2 parameter names (letters, digits, _ and ., starting with a letter; "
                "not a YAML word such as on, off, true or null)",
            )
        if len(set(names)) != 3:
            raise DesignError.bad_value(
                "ros2_names", ",".join(names), "the three names must differ (kp, kd, ki)"
            )


# Words a YAML 1.1 reader (ROS 2's) takes as booleans or null, not as names.
YAML_WORDS = frozenset("y yes n no true false on off null".split())


def _name(text: object, pattern: re.Pattern[str]) -> bool:
    """A name that lands unquoted in YAML and reads back as itself."""
    return (
        isinstance(text, str)
        and len(text) <= 255
        and pattern.fullmatch(text) is not None
        and text.strip("/").lower() not in YAML_WORDS
    )


ROS2_NODE = re.compile(r"/?[A-Za-z_][A-Za-z0-9_]*(/[A-Za-z_][A-Za-z0-9_]*)*")
ROS2_PARAM = re.compile(r"[A-Za-z][A-Za-z0-9_]*(\.[A-Za-z][A-Za-z0-9_]*)*")


@dataclass(frozen=True)
class Exported:
    """What an export writes: the gain set, the sign of B31 (for PX4), the fin limit, the
    comment lines (what was designed and how it checks) and a summary for JSON."""

    name: str
    gains: PID
    B31: float
    fin_limit_deg: float | None
    header: tuple[str, ...]
    summary: dict[str, Any] = field(default_factory=dict)
    #: the law the set flies in the loop (an autopilot's exports its parameters)
    law: Law | None = None
    #: the loop rate the law flew at (Hz), where the design's differs
    flown_rate_hz: float | None = None


def check_format(fmt: object) -> str:
    """``fmt`` when it is one of :data:`FORMATS`, else refused naming the keyword ``export``."""
    if not isinstance(fmt, str) or fmt not in FORMATS:
        raise DesignError.bad_value("export", fmt, f"use one of {', '.join(FORMATS)}")
    return fmt


def export_format(path: str | Path, fmt: str | None = None) -> str:
    """The format of an export to ``path``: ``fmt`` when given (one of :data:`FORMATS`), else
    what the file's suffix says (:data:`SUFFIXES`); refused when neither says one or the
    suffix says another (a ``.yaml`` file holding PX4 parameters; an ArduPilot file may be a
    ``.param`` or a QGroundControl ``.params``)."""
    p = Path(path)
    implied = SUFFIXES.get(p.suffix.lower())
    if fmt is not None and p.suffix.lower() in AGREES.get(fmt, ()):
        check_format(fmt)
        return fmt
    if fmt is None:
        if implied is None:
            raise DesignError.bad_value(
                "params_out",
                p,
                f"give export (--export) as one of {', '.join(FORMATS)}; the suffix "
                f"{p.suffix or '(none)'} does not say which",
            )
        return implied
    check_format(fmt)
    if implied is not None and implied != fmt:
        want = next(k for k, v in SUFFIXES.items() if v == fmt)
        raise DesignError.bad_value(
            "params_out",
            p,
            f"a {p.suffix} file reads as {implied}, not {fmt}; name it *{want}, or export "
            f"{implied} (--export {implied})",
        )
    return fmt


def check_exportable(
    fmt: str, options: ExportOptions, gains: PID | None = None, law: Law | None | str = "?"
) -> None:
    """Refuse an export that cannot be written, before anything is computed for it: an
    unknown format; an autopilot format for a law of another autopilot; for PX4 under
    auvid's own PID, no fin per command, or ``gains`` (when known) with an integral term,
    which PX4's law does not have. ``law``: the law that flew ("?": not known yet)."""
    check_format(fmt)
    if isinstance(law, str):  # the law not known yet: what the options alone say
        return
    kind = law.type if law is not None and law.closed_loop else "pid"
    if fmt == "ardupilot" and kind != "ardupilot":
        raise DesignError.bad_value(
            "export",
            fmt,
            f"an ArduPilot file holds the ardupilot law's parameters, and this fit flew the "
            f'{kind} law; fit a log flown under [controller] preset = "ardupilot", or export '
            "px4, ros2, toml or json",
        )
    if fmt != "px4":
        return
    if kind in ("px4-mc", "px4-uuv"):
        return
    if kind != "pid":
        raise DesignError.bad_value(
            "export", fmt, f"a PX4 file holds a PX4 law's parameters; this fit flew the {kind} law"
        )
    if options.fin_per_command_deg is None:
        raise DesignError(
            "the px4 export of auvid's PID needs the fin at PX4's pitch_u = +1: give "
            "fin_per_command_deg (on the command line --fin-per-command-deg; deg, signed in the "
            "logged fin's sign, e.g. minus the fin limit when full nose-up command is full fin "
            "on a vehicle with B31 < 0)"
        )
    if gains is not None:
        _px4_law(gains)


def _px4_law(gains: PID) -> None:
    if gains.has_integral:
        raise DesignError(
            f"Ki = {gains.ki:g}: PX4's UUV attitude controller has no integral term; export "
            "PD gains (nominal or robust) to PX4"
        )


def check_fin_sign(fin_per_command_deg: float, B31: float) -> None:
    """PX4's pitch_u = +1 is a nose-up torque: the fin it gives must pitch the nose up on the
    fitted model, a fin of the sign of B31 (a DesignError naming ``fin_per_command_deg``
    when the sign given contradicts it)."""
    if fin_per_command_deg * B31 < 0:
        raise DesignError.bad_value(
            "fin_per_command_deg",
            fin_per_command_deg,
            f"PX4's pitch_u = +1 is a nose-up torque, and on this model (B31 = {B31:.4g}) a "
            f"nose-up fin is {'negative' if B31 < 0 else 'positive'}: give "
            f"{-fin_per_command_deg:g} (the fin per command is signed, in the logged fin's sign)",
        )


def px4_parameters(gains: PID, B31: float, fin_per_command_deg: float) -> dict[str, float]:
    """UUV_PITCH_P and UUV_PITCH_D for auvid's ``gains`` (module docstring), the fin per
    command signed (the fin at pitch_u = +1, in the logged fin's sign)."""
    _px4_law(gains)
    if not (math.isfinite(fin_per_command_deg) and fin_per_command_deg != 0):
        raise DesignError.bad_value(
            "fin_per_command_deg",
            fin_per_command_deg,
            "give the fin at pitch_u = +1, deg, signed and not 0",
        )
    check_fin_sign(fin_per_command_deg, B31)
    s = math.radians(fin_per_command_deg)
    return {"UUV_PITCH_P": gains.kp / s, "UUV_PITCH_D": gains.kd / s}


def parameter_file(
    values: dict[str, float], layout: str, notes: tuple[str, ...], o: ExportOptions
) -> str:
    """An autopilot's parameter file: ``layout`` "mission-planner" (``NAME,VALUE``) or
    "qgc" (tab-separated vehicle id, component id, name, value, MAVLink type), each value in
    its type (the loop rates are integers, the gains REAL32)."""
    lines = _comments(notes)
    if layout == "qgc":
        lines += [f"# Onboard parameters for Vehicle {o.vehicle_id}", "#"]
        lines += ["# Vehicle-Id Component-Id Name Value Type"]
    for name, v in values.items():
        t = INTEGER_PARAMS.get(name, MAV_PARAM_TYPE_REAL32)
        text = str(int(round(v))) if t != MAV_PARAM_TYPE_REAL32 else f"{v:.9g}"
        if layout == "qgc":
            lines.append(f"{o.vehicle_id}\t{o.component_id}\t{name}\t{text}\t{t}")
        else:
            lines.append(f"{name},{text}")
    return "\n".join(lines) + "\n"


def _law_notes(e: Exported, law: Law) -> tuple[str, ...]:
    changed = ", ".join(f"{k} = {v:.6g}" for k, v in law.outer_gains.items())
    rate, flew = law.RATE_PARAMETER, e.flown_rate_hz
    unset: tuple[str, ...] = ()
    if flew is not None and law.rate_hz is not None and flew != law.rate_hz:
        if rate is not None:
            changed += f", {rate[0]} = {law.rate_hz:g} as designed (it flew at {flew:g})"
        else:
            unset = (
                f"Note: designed for a loop at {law.rate_hz:g} Hz, which no parameter here "
                f"sets (the law flew at {flew:g} Hz): fly it at {law.rate_hz:g} Hz.",
            )
    return (
        *e.header,
        f"The {law.type} law as the fit flew it, its outer gains set to the {e.name} gains "
        f"(Kp = {e.gains.kp:.6g}, Kd = {e.gains.kd:.6g}): {changed}; every other parameter "
        "as it flew.",
        *unset,
    )


def _ardupilot(e: Exported, o: ExportOptions) -> str:
    law = e.law
    if law is None or law.type != "ardupilot":
        check_exportable("ardupilot", o, e.gains, law)
    assert law is not None
    return parameter_file(law.parameters(), o.layout, _law_notes(e, law), o)


def _comments(lines: tuple[str, ...], mark: str = "#") -> list[str]:
    return [f"{mark} {ln}".rstrip() for ln in lines]


def _ros2(e: Exported, o: ExportOptions) -> str:
    kp, kd, ki = o.ros2_names
    lines = _comments(e.header) + _comments((LAW, "Kp rad/rad, Kd s, Ki 1/s."))
    lines += [
        f"{o.ros2_node}:",
        "  ros__parameters:",
        f"    {kp}: {e.gains.kp!r}",
        f"    {kd}: {e.gains.kd!r}",
        f"    {ki}: {e.gains.ki!r}",
    ]
    return "\n".join(lines) + "\n"


def _px4(e: Exported, o: ExportOptions) -> str:
    law = e.law
    if law is not None and law.type in ("px4-mc", "px4-uuv"):
        return parameter_file(law.parameters(), "qgc", _law_notes(e, law), o)
    check_exportable("px4", o)
    assert o.fin_per_command_deg is not None
    p = px4_parameters(e.gains, e.B31, o.fin_per_command_deg)
    s_deg = o.fin_per_command_deg
    notes = [
        *e.header,
        "PX4 uuv_att_control: pitch_u = -UUV_PITCH_P e_R_pitch - UUV_PITCH_D (q - q_sp), "
        "constrained to [-1, 1];",
        "e_R_pitch = sin(theta - theta_sp) for pure pitch (FRD body frame, nose up positive).",
        f"auvid: {LAW.replace(' + Ki int(theta - theta_r) dt', '')},",
        f"delta in the logged fin's sign; B31 = {e.B31:.4g}, so pitch_u = +1 (nose-up torque) "
        f"is delta = {s_deg:+g} deg.",
        f"UUV_PITCH_P = Kp / s, UUV_PITCH_D = Kd / s with s = {s_deg:+g} deg = "
        f"{math.radians(s_deg):+.6g} rad.",
    ]
    if e.fin_limit_deg is not None and abs(abs(s_deg) - e.fin_limit_deg) > 1e-9:
        notes.append(
            f"Note: PX4 saturates at {abs(s_deg):g} deg of fin, the design's fin "
            f"limit is {e.fin_limit_deg:g} deg."
        )
    if p["UUV_PITCH_P"] < 0 or p["UUV_PITCH_D"] < 0:
        notes.append("Warning: a negative gain; check the sign of the fin mapping.")
    lines = [f"# Onboard parameters for Vehicle {o.vehicle_id}", "#"]
    lines += _comments(tuple(notes)) + ["#", "# Vehicle-Id Component-Id Name Value Type"]
    for name, v in p.items():
        lines.append(f"{o.vehicle_id}\t{o.component_id}\t{name}\t{v:.9g}\t{MAV_PARAM_TYPE_REAL32}")
    return "\n".join(lines) + "\n"


def _toml(e: Exported, o: ExportOptions) -> str:
    lines = _comments(e.header) + _comments((f"{LAW}; paste into a log config.",))
    lines += [
        "[controller]",
        'type = "pid"',
        f"kp = {e.gains.kp!r}",
        f"kd = {e.gains.kd!r}",
        f"ki = {e.gains.ki!r}",
    ]
    if e.fin_limit_deg is not None:
        lines.append(f"fin_limit_deg = {e.fin_limit_deg!r}")
    return "\n".join(lines) + "\n"


def _json(e: Exported, o: ExportOptions) -> str:
    doc = {
        "gains": e.name,
        "Kp": e.gains.kp,
        "Kd": e.gains.kd,
        "Ki": e.gains.ki,
        "law": LAW,
        "units": {"Kp": "rad/rad", "Kd": "s", "Ki": "1/s"},
        "fin_limit_deg": e.fin_limit_deg,
        "notes": list(e.header),
        **e.summary,
    }
    return json.dumps(doc, indent=2, allow_nan=False) + "\n"


@checked_keywords
def export_gains(e: Exported, fmt: str, options: ExportOptions | None = None) -> str:
    """The file text of ``e`` in ``fmt`` (one of :data:`FORMATS`)."""
    o = options or ExportOptions()
    writers = {"ros2": _ros2, "px4": _px4, "ardupilot": _ardupilot, "toml": _toml, "json": _json}
    return writers[check_format(fmt)](e, o)
