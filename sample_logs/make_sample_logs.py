"""Make the sample logs (`make sample-logs`): three payload configurations, simulated.

Deterministic: the same seeds give byte-identical files (a test checks it). Usage:
``python make_sample_logs.py [LOGS_DIR [CONFIGS_DIR]]`` (default: here and ../configs).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

from auvid.analysis.decomposition import ErrorModel
from auvid.control import Controller
from auvid.logs.writers import (
    csv_config,
    json_config,
    ros2_config,
    write_csv,
    write_mcap_json,
    write_mcap_ros2,
)
from auvid.logs.writers_autopilot import write_dataflash, write_ulog
from auvid.models import SecondOrderModel, ThirdOrderModel
from auvid.synth import simulate_flight, synthesize

HERE = Path(__file__).resolve().parent
CONFIGS = HERE.parent / "configs"

# The mild PD controller that "flew" every sample log: delta = -(kp (theta - theta_r) + kd q).
CONTROLLER = {"kp": -1.0, "kd": -0.5, "ki": 0.0}

NOMINAL = ThirdOrderModel.from_tf([-1.35, -2.77], [1.0, 2.30, 1.74, 0.35])  # the paper's (37)
_G0 = SecondOrderModel(A33=-0.91, A34=-0.27, B31=-1.84)
# Forward-looking sonar: a lightly damped pitch mode that the flying controller hides; the
# second-order fit lands near the paper's Delta = 2.34 while J barely improves.
SONAR = ErrorModel(dA33=0.36, dA34=0.0, dB31=0.0, pe=-0.5, ze=-1.0, nominal=_G0).third_order()
# Towed sensor array: a slow extra mode with its zero near it; Delta near the paper's 0.23.
TSA = ErrorModel(dA33=-0.3, dA34=-0.1, dB31=0.2, pe=-0.1, ze=-0.22, nominal=_G0).third_order()

# Autopilot logs of the nominal VT475 (37), each flown by its firmware's law after 10 s
# disarmed (the fin is -20 deg at command +1; the log holds the command only).
ARDUSUB = {
    "ATC_ANG_PIT_P": 4.5,
    "ATC_RAT_PIT_P": 0.8,
    "ATC_RAT_PIT_I": 0.2,
    "ATC_RAT_PIT_D": 0.01,
    "ATC_RAT_PIT_FF": 0.0,
    "ATC_RAT_PIT_IMAX": 0.5,
    "ATC_RAT_PIT_FLTT": 10.0,
    "ATC_RAT_PIT_FLTE": 0.0,
    "ATC_RAT_PIT_FLTD": 10.0,
    "SCHED_LOOP_RATE": 100.0,
    "FRAME_CONFIG": 1.0,
}
PX4_UUV = {"UUV_PITCH_P": 4.0, "UUV_PITCH_D": 1.5}


def autopilot_logs(logs_dir: Path) -> None:
    """vt475-ardusub.bin (DataFlash, MANUAL then STABILIZE at 10 s, ATT/RATE at 25 Hz) and
    vt475-px4-uuv.ulg (ULog, MANUAL then AUTO_MISSION at 10 s, 50 Hz)."""
    sub = simulate_flight(
        "ardupilot",
        ARDUSUB,
        duration_s=180.0,
        rate_hz=25.0,
        seed=4,
        modes=((0.0, 19), (10.0, 0)),
        firmware="ArduSub V4.5.1 (sim)",
    )
    write_dataflash(logs_dir / "vt475-ardusub.bin", sub)
    uuv = simulate_flight(
        "px4-uuv", PX4_UUV, duration_s=180.0, rate_hz=50.0, seed=5, modes=((0.0, 0), (10.0, 3))
    )
    write_ulog(logs_dir / "vt475-px4-uuv.ulg", uuv)
    print("wrote vt475-ardusub.bin and vt475-px4-uuv.ulg")


PAYLOADS = {"vt475-nominal": (NOMINAL, 1), "vt475-sonar": (SONAR, 2), "vt475-tsa": (TSA, 3)}


def main(logs_dir: Path = HERE, configs_dir: Path = CONFIGS) -> None:
    ctl = Controller(**CONTROLLER)
    for name, (g3, seed) in PAYLOADS.items():
        log = synthesize(g3, ctl, kind="steps", seed=seed)
        write_mcap_ros2(logs_dir / f"{name}.mcap", log, ros2_config(name, CONTROLLER), seed=seed)
        write_mcap_json(logs_dir / f"{name}.json.mcap", log, json_config(name, CONTROLLER))
        write_csv(logs_dir / f"{name}.csv", log)
        (logs_dir / f"{name}.truth.json").write_text(
            json.dumps(
                {
                    "description": f"the model {name} was simulated from",
                    "third_order": g3.to_dict(),
                },
                indent=2,
            )
            + "\n"
        )
        cfg = csv_config(name, CONTROLLER)
        lines = [
            f"# {name}: CSV sample log, columns in degrees; the controller that flew.",
            f'name = "{name}"',
            f'logs = ["../sample_logs/{name}.csv"]  # for `auvid batch configs/{name}.toml`',
            "",
            "[signals]",
        ]
        lines += [f'{k} = "{v}"' for k, v in cfg["signals"].items()]
        lines += ["", "[controller]", 'type = "pid"']
        lines += [f"{k} = {v}" for k, v in CONTROLLER.items()]
        (configs_dir / f"{name}.toml").write_text("\n".join(lines) + "\n")
        fin = math.degrees(abs(log.delta).max())
        print(f"wrote {name}: {log.t.size} samples, {fin:.1f} deg max fin")
    autopilot_logs(logs_dir)


if __name__ == "__main__":
    import sys

    main(*(Path(a) for a in sys.argv[1:3]))
