"""The command line under signals and bad input, as a new user meets it.

SIGTERM (what `timeout`, CI and container runtimes send) is handled like
Ctrl-C; output paths that cannot be written, scenarios that cannot be flown,
marker IDs that are not on the target, files that are not recordings and
controller files that do not load each end in one `landsim: error:` line and
exit status 2, with nothing written.
"""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from proc_util import alive

from landsim.scenario import ScenarioError, scenario_from_dict

LINUX = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")


def _landsim(*args: str, timeout: float = 300, env: dict | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "landsim", *args], capture_output=True, text=True,
                          stdin=subprocess.DEVNULL, timeout=timeout, env=env, check=False)


def _one_error(proc: subprocess.CompletedProcess, *parts: str) -> str:
    """Exit 2 with a single `landsim: error:` line naming ``parts``."""
    assert proc.returncode == 2, (proc.returncode, proc.stderr[-2000:])
    err = proc.stderr
    assert "Traceback" not in err, err
    assert err.startswith("landsim: error: ") and err.count("\n") == 1, err
    for part in parts:
        assert part in err, err
    return err




def _processes_naming(text: str) -> list[int]:
    """PIDs of the live processes whose command line contains ``text``."""
    pids = []
    for p in Path("/proc").iterdir():
        if p.name.isdigit():
            try:
                cmdline = (p / "cmdline").read_bytes().decode(errors="replace")
            except OSError:
                continue
            if text in cmdline and alive(int(p.name)):
                pids.append(int(p.name))
    return pids


# ---------------------------------------------------------------- SIGTERM

SLOW_CONTROLLER = '''
import os
import time
from pathlib import Path

from landsim.controllers import load_controller


class Slow:
    """The baseline, slowed to ~20 control steps per wall second after 2 s of flight."""

    def __init__(self):
        self.inner = load_controller("baseline")

    def reset(self, scenario):
        self.inner.reset(scenario)

    def act(self, nav):
        if nav.t_s >= 2.0:
            Path(os.environ["LANDSIM_TEST_MARK"]).touch()
            time.sleep(0.05)
        return self.inner.act(nav)


def make_controller():
    return Slow()
'''


@LINUX
def test_sigterm_to_run_writes_the_summary_and_finishes_the_recording(tmp_path):
    controller = tmp_path / "slow.py"
    controller.write_text(SLOW_CONTROLLER)
    mark, out, rrd = tmp_path / "flying", tmp_path / "out", tmp_path / "episode.rrd"
    proc = subprocess.Popen(
        [sys.executable, "-m", "landsim", "run", "nominal", "--camera", "off", "--controller", str(controller),
         "--out", str(out), "--record", str(rrd)],
        stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        env=dict(os.environ, LANDSIM_TEST_MARK=str(mark)),
    )
    try:
        deadline = time.monotonic() + 240
        while not mark.exists():
            assert proc.poll() is None, proc.communicate()
            assert time.monotonic() < deadline, "the run never got 2 s into the flight"
            time.sleep(0.1)
        proc.send_signal(signal.SIGTERM)
        stdout, stderr = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 143, (proc.returncode, stderr[-2000:])
    assert "Traceback" not in stderr, stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["outcome"] == "interrupted" and "SIGTERM" in summary["reason"]
    assert summary["flight_time_s"] >= 2.0
    assert "INTERRUPTED" in stdout
    # the recording is finished under its own name, no hidden partial file is left
    assert rrd.is_file() and not [p.name for p in tmp_path.iterdir() if p.name.endswith(".partial")]
    from landsim.io.replay import verify

    assert "verified without error" in verify(rrd)


def _small_recording(path: Path) -> Path:
    import uuid

    import rerun as rr

    rec = rr.RecordingStream("landsim-test", recording_id=uuid.uuid4())
    rec.save(path)
    rec.log("x", rr.Scalars(1.0))
    rec.flush()
    rec.disconnect()
    return path


@LINUX
def test_sigterm_to_replay_web_takes_the_viewer_server_down(tmp_path):
    """The SIGTERM is sent the moment the address is printed (as a supervisor
    that read it would): no window in which the server is left behind."""
    from landsim.io.replay import _listening

    rrd = _small_recording(tmp_path / "small.rrd")
    proc = subprocess.Popen([sys.executable, "-m", "landsim", "replay", str(rrd), "--web"],
                            stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        line = proc.stdout.readline()  # printed once the viewer is up
        proc.send_signal(signal.SIGTERM)
        match = re.search(r"http://127\.0\.0\.1:(\d+)/\?url=rerun%2Bhttp://127\.0\.0\.1:(\d+)/", line)
        assert match, (line, proc.poll())
        ports = [int(g) for g in match.groups()]
        proc.wait(timeout=60)
        deadline = time.monotonic() + 5.0
        while (_processes_naming(str(rrd)) or any(map(_listening, ports))) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert not _processes_naming(str(rrd)), "the web viewer's server outlived the CLI"
        assert not any(map(_listening, ports)), f"ports {ports} still served after the CLI ended"
        assert proc.returncode == 143, proc.stderr.read()
    finally:
        for pid in _processes_naming(str(rrd)):  # only what this test started (its recording is in tmp_path)
            os.kill(pid, signal.SIGKILL)
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        proc.stdout.close()
        proc.stderr.close()


# ----------------------------------------------------------- output paths


@pytest.fixture
def places(tmp_path):
    (tmp_path / "afile").write_text("not a folder\n")
    (tmp_path / "sheet.png").mkdir()
    (tmp_path / "folder.toml").mkdir()
    return tmp_path


@pytest.mark.parametrize("args, names", [
    (["run", "--camera", "off", "--out", "/proc/landsim-test-out"], ["--out /proc/landsim-test-out", "'/proc'"]),
    (["run", "--camera", "off", "--out", "{tmp}/afile/run"], ["--out {tmp}/afile/run", "is a file, not a folder"]),
    (["reproduce", "--quick", "--out", "{tmp}/afile"], ["--out {tmp}/afile", "not a folder"]),
    (["target", "paper", "--out", "{tmp}/sheet.png"], ["--out {tmp}/sheet.png", "is a folder"]),
    (["target", "paper", "--out", "/proc/landsim-test.png"], ["--out /proc/landsim-test.png", "'/proc'"]),
    (["target", "{tmp}/folder.toml", "--out", "{tmp}/t.png"], ["{tmp}/folder.toml", "is a folder"]),
])
def test_unwritable_output_paths_exit_2_with_one_message(places, args, names):
    fill = lambda s: s.replace("{tmp}", str(places))
    _one_error(_landsim(*map(fill, args)), *map(fill, names))
    assert sorted(p.name for p in places.iterdir()) == ["afile", "folder.toml", "sheet.png"]  # nothing written


@pytest.mark.parametrize("record, names", [
    ("/proc/landsim-test.rrd", ["--record /proc/landsim-test.rrd", "'/proc'"]),
    ("{tmp}/afile/x.rrd", ["--record {tmp}/afile/x.rrd", "is a file, not a folder"]),
    ("{tmp}/sheet.png", ["--record {tmp}/sheet.png", ".rrd"]),
])
def test_an_unwritable_recording_leaves_no_out_folder(places, record, names):
    fill = lambda s: s.replace("{tmp}", str(places))
    out = places / "out"
    proc = _landsim("run", "--camera", "off", "--out", str(out), "--record", fill(record))
    assert not out.exists()  # the paths are checked before anything is created
    _one_error(proc, *map(fill, names))


def test_a_target_toml_that_is_a_folder_exits_2_from_run(places):
    scenario = places / "s.toml"
    scenario.write_text(f'[runway]\ntarget = "{places / "folder.toml"}"\n')
    out = places / "out"
    _one_error(_landsim("run", str(scenario), "--out", str(out)), "[runway] target", "is a folder")
    assert not out.exists()


# ------------------------------------------------- scenarios that cannot fly


@pytest.mark.parametrize("data, names", [
    ({"runway": {"length_m": 40.0, "threshold_to_aim_m": 50.0}}, ["[runway] length_m", "threshold_to_aim_m"]),
    ({"runway": {"length_m": 40.0, "threshold_to_aim_m": 40.0}}, ["[runway] length_m", "threshold_to_aim_m"]),
    ({"approach": {"lateral_offset_m": -160.0}}, ["[approach] lateral_offset_m", "[limits] max_lateral_m"]),
    ({"approach": {"lateral_offset_m": 20.0}, "limits": {"max_lateral_m": 20.0}},
     ["[approach] lateral_offset_m", "[limits] max_lateral_m"]),
    ({"limits": {"max_height_m": 30.0}}, ["[approach] distance_m", "glide_path_deg", "height_offset_m", "[limits] max_height_m"]),
    ({"approach": {"distance_m": 400.0, "height_offset_m": -40.0}}, ["[approach] distance_m", "height_offset_m", "ground"]),
    ({"approach": {"distance_m": 100.0, "glide_path_deg": 2.0, "height_offset_m": -3.4}}, ["height_offset_m", "ground"]),
])
def test_scenarios_that_cannot_be_flown_are_rejected(data, names):
    with pytest.raises(ScenarioError) as err:
        scenario_from_dict(data, name="bad")
    msg = str(err.value)
    for part in names:
        assert part in msg, msg
    assert "\n" not in msg


def test_flyable_edges_still_load():
    sc = scenario_from_dict({"runway": {"length_m": 41.0, "threshold_to_aim_m": 40.0},
                             "approach": {"lateral_offset_m": 149.0, "distance_m": 50.0, "height_offset_m": -2.0}},
                            name="edge")
    assert sc.approach.lateral_offset_m == 149.0


def test_cli_rejects_an_unflyable_scenario_before_flying(tmp_path):
    bad = tmp_path / "box.toml"
    bad.write_text("[approach]\nlateral_offset_m = 160.0\n")
    _one_error(_landsim("run", str(bad), "--camera", "off", "--out", str(tmp_path / "out")),
               "[approach] lateral_offset_m", "[limits] max_lateral_m")
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("ids, names", [
    ("21,999", ["[faults] occluded_markers", "999", "21-35"]),  # not on the `landing` target
    ("２１", ["[faults] occluded_markers", "２１"]),  # full-width digits: str.isdigit() is true for them
    ("²", ["[faults] occluded_markers", "²"]),  # superscript two: int() fails on it
])
def test_occluded_markers_must_be_ids_of_the_target(tmp_path, ids, names):
    bad = tmp_path / "occ.toml"
    bad.write_text(f'[faults]\noccluded_markers = "{ids}"\n', encoding="utf-8")
    env = dict(os.environ, PYTHONIOENCODING="utf-8")
    _one_error(_landsim("run", str(bad), "--camera", "off", "--out", str(tmp_path / "out"), env=env), *names)
    assert not (tmp_path / "out").exists()


# ------------------------------------------------------ replay of a non-recording


@pytest.mark.parametrize("content", [b"", b"date,value\n1,2\n"])
@pytest.mark.parametrize("web", [False, True])
def test_replay_refuses_a_file_that_is_not_a_recording(tmp_path, content, web):
    fake = tmp_path / "not-a-recording.rrd"
    fake.write_bytes(content)
    called = tmp_path / "viewer-started"
    stub = tmp_path / "rerun"  # stands in for the viewer: never started on a refused file
    stub.write_text(f'#!/bin/sh\necho "$@" >> "{called}"\nexit 0\n')
    stub.chmod(0o755)
    env = dict(os.environ, RERUN_CLI_PATH=str(stub))
    proc = _landsim("replay", str(fake), *(["--web"] if web else []), timeout=120, env=env)
    _one_error(proc, str(fake), "not a Rerun recording")
    assert not called.exists()


# -------------------------------------------------------- controller files


@pytest.mark.parametrize("source, names", [
    ("def make_controller(:\n    pass\n", ["syntax error", "line 1"]),
    ("def make_controller():\n    raise RuntimeError('no gains file')\n", ["make_controller()", "RuntimeError", "no gains file"]),
    ("import landsim_no_such_module\n", ["cannot be imported", "ModuleNotFoundError"]),
])
def test_a_controller_file_that_does_not_load_exits_2(tmp_path, source, names):
    controller = tmp_path / "mine.py"
    controller.write_text(source)
    proc = _landsim("run", "--camera", "off", "--controller", str(controller), "--out", str(tmp_path / "out"))
    _one_error(proc, f"landsim: error: --controller {controller}:", *names)
    assert not (tmp_path / "out").exists()


# -------------------------------------------------------------- stale text


def test_help_and_docstrings_describe_the_code_as_it_is():
    proc = _landsim("run", "--help", timeout=60)
    assert proc.returncode == 0 and ".zip" in proc.stdout
    import landsim.control.baseline
    import landsim.envs

    for doc in (landsim.envs.__doc__, landsim.control.baseline.__doc__):
        assert not re.search(r"\blater\b|\bfor now\b", doc), doc
