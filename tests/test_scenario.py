"""Scenario files: built-ins load, bad files give one clear error (and the CLI exits 2, writing nothing)."""

import subprocess
import sys
from pathlib import Path

import pytest

from landsim.scenario import ScenarioError, builtin_scenarios, load_scenario, scenario_from_dict, schema_text

REQUIRED = {"nominal", "crosswind", "turbulent", "offset-start"}


def test_builtins_load_and_describe_themselves():
    names = set(builtin_scenarios())
    assert REQUIRED <= names
    for name in names:
        sc = load_scenario(name)
        assert sc.name == name
        assert sc.description and "\n" not in sc.description


def test_crosswind_scenario_has_at_least_5_mps_crosswind_and_turbulence():
    sc = load_scenario("crosswind")
    assert abs(sc.crosswind_mps) >= 5.0
    assert sc.wind.turbulence != "none" and sc.wind.turbulence_w20_mps > 0


def test_user_file_works_like_a_builtin(tmp_path):
    p = tmp_path / "mine.toml"
    p.write_text('description = "mine"\n[approach]\ndistance_m = 300.0\n[wind]\nspeed_mps = 3\nfrom_deg = 45\n')
    sc = load_scenario(p)
    assert sc.name == "mine" and sc.approach.distance_m == 300.0
    assert sc.wind.speed_mps == 3.0 and isinstance(sc.wind.speed_mps, float)


@pytest.mark.parametrize(
    "text, must_name",
    [
        ("[wind]\nspeeed_mps = 3.0\n", ["speeed_mps", "speed_mps"]),  # unknown key, with a suggestion
        ("[wind]\nspeed_mps = \"fast\"\n", ["[wind] speed_mps", "number"]),  # wrong type
        ("[wind]\nspeed_mps = -1.0\n", ["[wind] speed_mps", "between 0.0 and 25.0"]),  # out of range
        ("[sensors]\ncamera_hz = 7\n", ["camera_hz", "divide"]),  # not a divisor of 120 Hz
        ("[wind]\nturbulence = \"strong\"\n", ["turbulence", "milspec"]),  # not a choice
        ("[approach]\nairspeed_mps = true\n", ["airspeed_mps", "number"]),  # bool is no number
        ("[runwya]\nlength_m = 100.0\n", ["runwya", "runway"]),  # unknown section
        ("wind = 3\n", ["[wind]", "table"]),
        ("[wind\n", ["not valid TOML"]),
        ("[airframe]\nmass_kg = 6.0\n", ["[airframe] mass_kg", "between 3.4 and 5.0 kg"]),  # above the X8's MTOW
        ("[airframe]\ncg_offset_m = -0.05\n", ["[airframe] cg_offset_m", "between -0.02 and 0.02 m"]),
        ("[airframe]\nlift_scale = 0.5\n", ["[airframe] lift_scale", "between 0.7 and 1.3"]),
        ("[airframe]\nmotor_power = 1.0\n", ["motor_power", "motor_power_scale"]),  # unknown key, suggested
        ("[atmosphere]\nisa_temperature_deviation_k = 45.0\n",
         ["[atmosphere] isa_temperature_deviation_k", "between -40.0 and 40.0 K"]),
    ],
)
def test_bad_files_name_the_field_and_the_fix(tmp_path, text, must_name):
    p = tmp_path / "bad.toml"
    p.write_text(text)
    with pytest.raises(ScenarioError) as err:
        load_scenario(p)
    msg = str(err.value)
    for part in must_name:
        assert part in msg, msg
    assert "\n" not in msg


def test_missing_file_and_unknown_name():
    with pytest.raises(ScenarioError, match="does not exist"):
        load_scenario("no/such/file.toml")
    with pytest.raises(ScenarioError, match="no built-in scenario named 'nominall'"):
        load_scenario("nominall")


def test_schema_lists_every_field():
    text = schema_text()
    for key in ("[runway] heading_deg", "[approach] glide_path_deg", "[wind] turbulence_seed", "[sensors] camera_hz", "[limits] time_s"):
        assert key in text


def test_cli_bad_scenario_exits_2_and_writes_nothing(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[wind]\nspeed_mps = 99.0\n")
    out = tmp_path / "out"
    proc = subprocess.run(
        [sys.executable, "-m", "landsim", "run", str(bad), "--out", str(out)],
        capture_output=True, text=True, stdin=subprocess.DEVNULL, timeout=120,
    )
    assert proc.returncode == 2
    assert "[wind] speed_mps" in proc.stderr and "between" in proc.stderr
    assert proc.stderr.count("\n") == 1  # one message
    assert not out.exists()


def test_cli_lists_scenarios():
    proc = subprocess.run([sys.executable, "-m", "landsim", "scenarios"], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0
    for name in REQUIRED:
        assert name in proc.stdout


def test_cli_untrimmable_scenario_exits_2_and_writes_nothing(tmp_path):
    steep = tmp_path / "steep.toml"
    steep.write_text("[approach]\nglide_path_deg = 11.0\nairspeed_mps = 12.0\n")
    out = tmp_path / "out"
    proc = subprocess.run(
        [sys.executable, "-m", "landsim", "run", str(steep), "--out", str(out)],
        capture_output=True, text=True, stdin=subprocess.DEVNULL, timeout=120,
    )
    assert proc.returncode == 2
    assert "cannot be trimmed" in proc.stderr and "shallower glide path" in proc.stderr
    assert proc.stdout == ""  # JSBSim's own trim chatter is silenced
    assert not out.exists()


def test_readme_shows_the_current_schema():
    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text(encoding="utf-8")
    assert schema_text() in readme, "README's scenario table is stale: paste `python -m landsim scenarios --schema`"


def test_the_core_loop_checks_occluded_markers_against_its_target():
    # Not only the CLI: a Simulation (and so the Gymnasium env) with the camera
    # refuses occluded IDs that are not on the scenario's target.
    from landsim.sim import Simulation

    sc = scenario_from_dict({"faults": {"occluded_markers": "21,999"}}, name="occ")
    with pytest.raises(ValueError, match=r"occluded_markers.*999 is not on the target 'landing'"):
        Simulation(sc, seed=0, navigation="estimate")
    Simulation(scenario_from_dict({"faults": {"occluded_markers": "21,22"}}, name="occ"), seed=0, navigation="estimate")
