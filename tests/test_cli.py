"""The `erg` command end to end, as a subprocess: exit codes, output files, messages."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

import erg.scenarios


def erg_cli(*args, cwd=None):
    return subprocess.run(
        [sys.executable, "-m", "erg", *map(str, args)], capture_output=True, text=True, cwd=cwd, timeout=300
    )


PLOTS = {"joint_positions", "torques", "joint_speeds", "ee_speed", "distances", "delta", "arm_3d"}


def test_simulate_writes_metrics_log_and_plots(tmp_path):
    out = tmp_path / "reach"
    r = erg_cli("simulate", "reach", "--out", out, "--duration", 1)
    assert r.returncode == 0, r.stderr
    assert {p.name for p in out.iterdir()} == {"metrics.json", "log.npz"} | {f"{p}.png" for p in PLOTS}
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["violations"] == 0 and metrics["ticks"] == 1000
    assert metrics["engine"] == "pinocchio"
    # The summary table and the progress bar.
    assert "worst margin" in r.stdout and "joint_speed" in r.stdout and "step time" in r.stdout
    assert "100%" in r.stderr


def test_default_output_folder_and_no_plots(tmp_path):
    r = erg_cli("simulate", "infeasible", "--duration", 0.2, "--no-plots", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert {p.name for p in (tmp_path / "erg-out" / "infeasible").iterdir()} == {"metrics.json", "log.npz"}


def test_scenarios_lists_the_builtins():
    r = erg_cli("scenarios")
    assert r.returncode == 0
    for name, description in erg.scenarios.builtin().items():
        assert name in r.stdout and description in r.stdout


# A ball thrown at the arm 1 m/s faster than the governor was told (speed = 0): the arm
# cannot get out of the way, so the run must report the penetration and exit 1.
THROWN = """
[scenario]
duration = 0.4

[[obstacles]]
kind = "sphere"
center = [1.2, 0.0, 0.49]
radius = 0.05
motion = [{ time = 0.0, center = [1.2, 0.0, 0.49] }, { time = 0.4, center = [0.1, 0.0, 0.49] }]

[[references]]
time = 0.0
q = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]
"""


def test_violation_exits_1(tmp_path):
    path = tmp_path / "thrown.toml"
    path.write_text(THROWN)
    r = erg_cli("simulate", path, "--out", tmp_path / "out", "--no-plots")
    assert r.returncode == 1, r.stdout + r.stderr
    metrics = json.loads((tmp_path / "out" / "metrics.json").read_text())
    assert metrics["classes"]["obstacles"]["violations"] > 0
    assert metrics["classes"]["obstacles"]["first_violation"] is not None


@pytest.mark.parametrize(
    "args, message",
    [
        (("simulate", "no-such-scenario"), "no built-in scenario of that name"),
        (("simulate", "reach", "--duration", "-1"), "duration must be > 0"),
        (("simulate", "reach", "--duration", "soon"), "invalid float value"),
        (("simulate",), "the following arguments are required"),
        (("simulate", "reach", "--engine", "bullet"), "engine must be one of 'pinocchio', 'mujoco', got 'bullet'"),
    ],
)
def test_bad_input_exits_2(args, message):
    r = erg_cli(*args)
    assert r.returncode == 2
    assert message in r.stderr


def test_malformed_file_exits_2_naming_the_field(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text(THROWN.replace("radius = 0.05", "radius = -0.05"))
    r = erg_cli("simulate", path, "--out", tmp_path / "out")
    assert r.returncode == 2
    assert f"{path}: scenario obstacles[0].radius must be > 0, got -0.05" in r.stderr
    assert not (tmp_path / "out").exists()
