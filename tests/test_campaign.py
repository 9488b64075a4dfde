"""Campaigns: the spec, the episodes it stands for, the local pool and a real
local Ray instance giving the same rows, resuming after the driver is killed,
retrying an episode whose worker is killed, bad specs refused with nothing
written, the statistics against hand-computed values, and a worst case that
`landsim run` reproduces bit for bit.

Every campaign here flies the real loop (JSBSim and the baseline autopilot on
the truth: about 0.1 s per episode) in spawned worker processes.
"""

from __future__ import annotations

import dataclasses
import io
import json
import math
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
from proc_util import alive, children

from landsim.campaign.run import run_campaign
from landsim.campaign.spec import CampaignSpecError, episode_seed, load_spec, spec_from_dict
from landsim.campaign.store import read_results
from landsim.judge import NO_TOUCHDOWN_MARGIN, SuccessBounds
from landsim.stats import wilson_interval

SMALL = """\
name = "small"
seed = 7
episodes = 5

[scenarios]
names = ["nominal", "crosswind"]

[envelope]
"wind.headwind_mps" = [-2.0, 6.0]
"approach.height_offset_m" = [-5.0, 5.0]

[sampling]
method = "lhs"

[run]
loop = "truth"

[report]
group_by = ["scenario"]
worst = 2
"""


def _write(folder: Path, text: str, name: str = "spec.toml") -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / name
    path.write_text(text)
    return path


def _landsim(*args: str, cwd=None, env=None, timeout: float = 600) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "landsim", *args], capture_output=True, text=True, cwd=cwd,
                          stdin=subprocess.DEVNULL, timeout=timeout, env=env, check=False)


def _content(table) -> dict[str, list]:
    """The columns that are a function of the spec and the index (not the run's own ``run_*``)."""
    return {c: table.column(c).to_pylist() for c in table.column_names if not c.startswith("run_")}


def _columns(table) -> dict[str, list]:
    return {c: table.column(c).to_pylist() for c in table.column_names}


def _same(a: dict[str, list], b: dict[str, list], skip=()) -> None:
    assert set(a) == set(b)
    for c in a:
        if c in skip:
            continue
        for i, (x, y) in enumerate(zip(a[c], b[c], strict=True)):
            assert x == y or (isinstance(x, float) and math.isnan(x) and math.isnan(y)), (c, i, x, y)


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The small campaign flown once on the local pool (2 workers)."""
    folder = tmp_path_factory.mktemp("reference")
    spec = load_spec(_write(folder, SMALL))
    run = run_campaign(spec, folder / "out", workers=2, progress=False)
    return spec, folder / "out", run


# ------------------------------------------------------------------ statistics
def test_wilson_interval_against_hand_computed_values():
    # 18 of 20: p = 0.9, z = 1.959964, z^2/n = 0.192073, centre 0.996036, half 0.162818 (by hand)
    lo, hi = wilson_interval(18, 20)
    assert lo == pytest.approx(0.69897, abs=2e-5) and hi == pytest.approx(0.97213, abs=2e-5)
    assert wilson_interval(0, 10) == (0.0, pytest.approx(0.27753, abs=2e-5))  # upper = z^2/(n + z^2)
    assert wilson_interval(10, 10) == (pytest.approx(1 - 0.27753, abs=2e-5), 1.0)
    assert wilson_interval(0, 0) == (0.0, 1.0)
    # 50 of 100 at 90 %: z = 1.644854, centre 0.513528, half 0.083348, denominator 1.027055 (by hand)
    assert wilson_interval(50, 100, 0.90)[0] == pytest.approx(0.41885, abs=2e-5)
    with pytest.raises(ValueError, match="cannot exceed"):
        wilson_interval(3, 2)


def test_margin_against_hand_computed_values():
    b = SuccessBounds(along_m=10.0, across_m=2.0, sink_rate_mps=1.0)
    td = {"along_m": -4.0, "across_m": 0.5, "sink_rate_mps": 0.3}
    assert b.margin("landed", td) == pytest.approx(0.6)  # min(1 - 0.4, 1 - 0.25, 1 - 0.3)
    assert b.margin("landed", {**td, "across_m": -3.0}) == pytest.approx(-0.5)  # 1.5 x the bound
    assert b.margin("landed", {**td, "sink_rate_mps": 1.0}) == pytest.approx(0.0)
    assert b.contains("landed", {**td, "sink_rate_mps": 1.0})
    assert b.margin("crashed", {**td, "sink_rate_mps": 2.5}) == pytest.approx(-1.5, abs=1e-6)
    assert b.margin("out-of-bounds", td) < 0.0  # figures inside, outcome not: out of bounds
    assert b.margin("timeout", None) == NO_TOUCHDOWN_MARGIN == -1.0


def test_newcombe_paired_interval_against_a_published_example():
    from landsim.campaign.compare import newcombe_paired_interval

    # Fagerland, Lydersen and Laake (2017), Statistical Analysis of Contingency Tables, ch. 8: the
    # paired 2x2 table 59 / 6 / 16 / 80 has the Newcombe square-and-add interval -0.1186 to -0.0046
    lo, hi = newcombe_paired_interval(59, 6, 16, 80)
    assert lo == pytest.approx(-0.1186, abs=1e-4) and hi == pytest.approx(-0.0046, abs=1e-4)
    assert newcombe_paired_interval(10, 0, 0, 10)[0] < 0.0 < newcombe_paired_interval(10, 0, 0, 10)[1]


# ------------------------------------------------------------------------ spec
def test_episodes_derive_from_the_campaign_seed_and_index_only(tmp_path):
    spec = load_spec(_write(tmp_path, SMALL))
    eps = spec.episodes()
    assert len(eps) == spec.episode_count() == 10 and [e.index for e in eps] == list(range(10))
    assert [e.scenario for e in eps] == ["nominal"] * 5 + ["crosswind"] * 5
    assert all(e.seed == episode_seed(7, e.index) for e in eps) and len({e.seed for e in eps}) == 10
    # Latin hypercube: each of the 5 strata of each range is hit exactly once
    for key, (lo, hi) in (("wind.headwind_mps", (-2.0, 6.0)), ("approach.height_offset_m", (-5.0, 5.0))):
        strata = sorted(int((e.params[key] - lo) / (hi - lo) * 5) for e in eps[:5])
        assert strata == [0, 1, 2, 3, 4]
    # the same envelope points for both base scenarios (paired), and the same again on reload
    assert [e.params for e in eps[:5]] == [e.params for e in eps[5:]]
    assert load_spec(tmp_path / "spec.toml").episodes() == eps


def test_grid_is_the_product_of_its_axes(tmp_path):
    text = SMALL.replace('method = "lhs"', 'method = "grid"\ngrid_points = 3').replace("episodes = 5", "episodes = 2")
    text = text.replace('"approach.height_offset_m" = [-5.0, 5.0]', '"wind.turbulence" = { values = ["none", "milspec"] }\n'
                        '"wind.turbulence_w20_mps" = [2.0, 4.0]')
    spec = load_spec(_write(tmp_path, text))
    eps = spec.episodes()
    assert len(eps) == 2 * (3 * 2 * 3) * 2  # scenarios x grid points x seeds per point
    assert sorted({e.params["wind.headwind_mps"] for e in eps}) == [-2.0, 2.0, 6.0]
    assert {e.params["wind.turbulence"] for e in eps} == {"none", "milspec"}


def test_wind_components_become_speed_and_direction_for_the_runway(tmp_path):
    spec = load_spec(_write(tmp_path, SMALL))
    ep = spec.episodes()[7]  # crosswind scenario: runway heading 90 deg
    doc = spec.scenario_document(ep)
    head, cross = ep.params["wind.headwind_mps"], 0.0
    rel = math.radians(doc["wind"]["from_deg"] - doc["runway"]["heading_deg"])
    assert doc["wind"]["speed_mps"] * math.cos(rel) == pytest.approx(head)
    assert doc["wind"]["speed_mps"] * math.sin(rel) == pytest.approx(cross, abs=1e-9)


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (("[envelope]", '[envelope]\n"wind.sped_mps" = [0.0, 1.0]'), "did you mean 'wind.speed_mps'"),
        (("[envelope]", '[envelope]\n"wind.speed_mps" = [0.0, 99.0]'), "out of range"),
        (("[envelope]", '[envelope]\n"wind.turbulence" = ["none", "milspec"]'), "takes a set"),
        (('method = "lhs"', 'method = "sobol"'), "use one of 'grid', 'uniform', 'lhs'"),
        (('loop = "truth"', 'loop = "fastest"'), "[run] loop = 'fastest' is not allowed"),
        (('loop = "truth"', 'loop = "truth"\nsensing = "blurry"'), "[run] sensing = 'blurry' is not allowed"),
        (('loop = "truth"', 'loop = "truth"\ncontroller = "nope.py"'), "[run] controller = 'nope.py': no such file"),
        (('names = ["nominal", "crosswind"]', 'names = ["nominal", "calm"]'), "no built-in scenario named 'calm'"),
        (("episodes = 5", "episodes = 0"), "episodes = 0 must be an integer between 1"),
        (('group_by = ["scenario"]', 'group_by = ["wind.speed_mps"]'), "neither \"scenario\" nor an [envelope] key"),
        (("[run]", "[rn]"), "unknown key 'rn' in the top level"),
    ],
)
def test_bad_specs_are_refused_naming_the_key(tmp_path, change, message):
    old, new = change
    assert old in SMALL
    path = _write(tmp_path, SMALL.replace(old, new, 1))
    with pytest.raises(CampaignSpecError) as err:
        load_spec(path)
    assert message in str(err.value), str(err.value)


def test_a_bad_spec_exits_2_and_writes_nothing(tmp_path):
    path = _write(tmp_path / "spec", SMALL.replace('"wind.headwind_mps"', '"wind.headwnd_mps"'))
    out = tmp_path / "out"
    proc = _landsim("campaign", str(path), "--out", str(out))
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.startswith("landsim: error: ") and proc.stderr.count("\n") == 1, proc.stderr
    assert "wind.headwnd_mps" in proc.stderr and "did you mean 'wind.headwind_mps'" in proc.stderr
    assert not out.exists() and sorted(p.name for p in tmp_path.iterdir()) == ["spec"]
    assert not (tmp_path / "spec" / "landsim-runs").exists()
    # an output folder with other files in it is refused, and left as it was
    out.mkdir()
    (out / "mine.txt").write_text("x")
    proc = _landsim("campaign", str(_write(tmp_path / "spec", SMALL)), "--out", str(out))
    assert proc.returncode == 2 and "other files in it" in proc.stderr, proc.stderr
    assert sorted(p.name for p in out.iterdir()) == ["mine.txt"]


# -------------------------------------------------------------------- backends
def test_local_campaign_results(reference):
    spec, out, run = reference
    t = run.table
    assert t.num_rows == 10 and t.column("index").to_pylist() == list(range(10))
    assert t.column("seed").to_pylist() == [e.seed for e in spec.episodes()]
    assert set(t.column("spec_hash").to_pylist()) == {spec.content_hash}
    assert all(t.column("flown").to_pylist())
    # the baseline lands these gentle episodes, and the figures are those of real flights
    assert t.column("outcome").to_pylist().count("landed") >= 9
    sink = np.array(t.column("td_sink_rate_mps").to_pylist())
    assert np.all((sink > 0.05) & (sink < 1.5))
    ok = np.array(t.column("success").to_pylist())
    assert np.array_equal(ok, np.array(t.column("margin").to_pylist()) >= 0.0)
    # the rows on disk are the table, once each; no parts are left
    assert pq.read_table(out / "episodes.parquet").num_rows == 10 and not list((out / "parts").iterdir())


def test_ray_gives_the_same_rows_as_the_local_pool(reference, tmp_path):
    spec, _, run = reference
    ray_run = run_campaign(spec, tmp_path / "ray", workers=2, backend="ray", progress=False, report=False)
    assert ray_run.backend == "ray"
    _same(_content(run.table), _content(ray_run.table))
    # and one worker gives them too
    one = run_campaign(spec, tmp_path / "one", workers=1, progress=False, report=False)
    _same(_content(run.table), _content(one.table))


def test_resume_after_the_driver_is_killed_flies_each_episode_once(reference, tmp_path):
    spec, _, run = reference
    text = SMALL.replace("episodes = 5", "episodes = 40")  # 80 episodes: several seconds on 2 workers
    path = _write(tmp_path / "spec", text)
    out = tmp_path / "out"
    env = dict(os.environ, LANDSIM_CAMPAIGN_FLUSH_S="0")  # a part per row: the kill finds rows on disk
    proc = subprocess.Popen([sys.executable, "-m", "landsim", "campaign", str(path), "--out", str(out), "--workers", "2"],
                            stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=env,
                            start_new_session=True)
    try:
        deadline = time.monotonic() + 300
        while len(list((out / "parts").glob("part-*.parquet"))) < 10 if (out / "parts").is_dir() else True:
            assert proc.poll() is None, proc.stderr.read()
            assert time.monotonic() < deadline
            time.sleep(0.05)
        workers = children(proc.pid)
        assert workers
        os.kill(proc.pid, signal.SIGKILL)  # the driver only; its workers notice and exit
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
        proc.stderr.close()
    partial = read_results(out)
    assert 10 <= partial.num_rows < 80, partial.num_rows
    assert not (out / "episodes.parquet").exists()
    proc2 = _landsim("campaign", str(path), "--out", str(out), "--workers", "2", "--resume")
    assert proc2.returncode == 0, proc2.stderr[-3000:]
    assert f"{80 - partial.num_rows} episodes flown" in proc2.stdout and f"({partial.num_rows} already done)" in proc2.stdout
    table = pq.read_table(out / "episodes.parquet")
    assert table.column("index").to_pylist() == list(range(80))  # every episode, exactly once
    # the same rows as one uninterrupted flight would give: the first 5 + 5 of the design match the reference's seeds
    fresh = run_campaign(load_spec(path), tmp_path / "fresh", workers=2, progress=False, report=False)
    _same(_content(fresh.table), _content(table))
    # the processes of the killed driver did not outlive it
    deadline = time.monotonic() + 10.0
    while any(map(alive, workers)) and time.monotonic() < deadline:
        time.sleep(0.2)
    assert not any(map(alive, workers)), [p for p in workers if alive(p)]






KILLER = """\
import os, signal
from pathlib import Path

from landsim.controllers import load_controller

MARK = Path({mark!r})
VICTIM_SEED = {seed}


class Killer:
    \"\"\"The baseline, but the first time it meets episode VICTIM_SEED its process is SIGKILLed.\"\"\"

    def __init__(self):
        self.inner = load_controller("baseline")

    def reset(self, scenario):
        if scenario.seed == VICTIM_SEED and not MARK.exists():
            MARK.touch()
            os.kill(os.getpid(), signal.SIGKILL)
        self.inner.reset(scenario)

    def act(self, nav):
        return self.inner.act(nav)


def make_controller():
    return Killer()
"""


@pytest.mark.parametrize("backend", ["local", "ray"])
def test_an_episode_whose_worker_is_killed_is_flown_again(reference, tmp_path, backend):
    spec, _, run = reference
    victim = 3
    controller = tmp_path / "killer.py"
    controller.write_text(KILLER.format(mark=str(tmp_path / "killed-once"), seed=episode_seed(7, victim)))
    path = _write(tmp_path, SMALL.replace('loop = "truth"', f'loop = "truth"\ncontroller = "{controller}"'))
    killed = run_campaign(load_spec(path), tmp_path / "out", workers=2, backend=backend, progress=False, report=False)
    assert (tmp_path / "killed-once").exists()  # the worker was killed once
    assert killed.table.column("index").to_pylist() == list(range(10))
    if backend == "local":
        attempts = killed.table.column("run_attempts").to_pylist()
        assert attempts[victim] == 2 and attempts.count(1) >= 8, attempts
    # the flights are those of the plain baseline (other controller file: other spec hash and case-file comment)
    _same(_content(run.table), _content(killed.table), skip=("spec_hash", "scenario_toml"))


# --------------------------------------------------------------------- outputs
def test_report_and_the_worst_case_reproduced_by_landsim_run(reference, tmp_path):
    spec, out, run = reference
    summary = json.loads((out / "summary.json").read_text())
    n_ok = sum(run.table.column("success").to_pylist())
    assert summary["overall"]["successes"] == n_ok and summary["overall"]["flown"] == 10
    lo, hi = wilson_interval(n_ok, 10)
    assert summary["overall"]["success_interval"] == [pytest.approx(lo), pytest.approx(hi)]
    report = (out / "report.md").read_text()
    for name in ("dispersion.png", "sink.png"):
        assert (out / name).stat().st_size > 10_000 and name in report
    worst = summary["worst"][0]
    rows = run.table.to_pylist()
    assert worst["margin"] == pytest.approx(min(r["margin"] for r in rows))
    case = out / worst["file"]
    assert case.is_file() and worst["command"] in case.read_text()
    # the command in the case file flies the case again: the same touchdown, bit for bit
    row = next(r for r in rows if r["index"] == worst["index"])
    args = worst["command"].split()[3:]  # after "python -m landsim"
    args[1] = str(case)
    proc = _landsim(*args, "--out", str(tmp_path / "again"))
    assert proc.returncode == 0, proc.stderr[-2000:]
    td = json.loads((tmp_path / "again" / "summary.json").read_text())["touchdown"]
    assert td["along_m"] == pytest.approx(row["td_along_m"], abs=1e-3)  # summary.json rounds to 1 mm
    assert td["sink_rate_mps"] == pytest.approx(row["td_sink_rate_mps"], abs=1e-3)


def test_compare_a_campaign_with_itself_and_refuse_other_episodes(reference, tmp_path):
    spec, out, run = reference
    proc = _landsim("campaign", "--compare", str(out), str(out), "--out", str(tmp_path / "cmp"))
    assert proc.returncode == 0, proc.stderr
    result = json.loads((tmp_path / "cmp" / "compare.json").read_text())
    blob = json.dumps(result)
    assert result["paired"] == 10 and '"only_a": 0' in blob and '"only_b": 0' in blob
    other = run_campaign(spec_from_dict({**_toml(SMALL), "seed": 8}, name="other"), tmp_path / "other",
                         workers=2, progress=False, report=False)
    assert other.table.num_rows == 10
    proc = _landsim("campaign", "--compare", str(out), str(tmp_path / "other"))
    assert proc.returncode == 2 and "seed" in proc.stderr, proc.stderr


def _toml(text: str) -> dict:
    import tomllib

    return tomllib.loads(text)


def test_cli_refuses_to_overwrite_and_resumes_a_finished_campaign(reference, tmp_path):
    spec, out, run = reference
    path = Path(spec.source)
    proc = _landsim("campaign", str(path), "--out", str(out))
    assert proc.returncode == 2 and "--resume" in proc.stderr, proc.stderr
    other = _write(tmp_path, SMALL.replace("seed = 7", "seed = 9"))
    proc = _landsim("campaign", str(other), "--out", str(out), "--resume")
    assert proc.returncode == 2 and "another campaign" in proc.stderr, proc.stderr
    before = (out / "episodes.parquet").read_bytes()
    proc = _landsim("campaign", str(path), "--out", str(out), "--resume", "--fail-under", "1.01")
    assert proc.returncode == 2, proc.stderr  # a rate above 1 is bad input
    proc = _landsim("campaign", str(path), "--out", str(out), "--resume")
    assert proc.returncode == 0 and "0 episodes flown" in proc.stdout, proc.stderr
    # the report is written again from the folder alone
    (out / "report.md").unlink()
    proc = _landsim("campaign", "--report", str(out))
    assert proc.returncode == 0 and "success: " in proc.stdout, proc.stderr
    assert "## Worst cases" in (out / "report.md").read_text()
    # rows made by other code are not mixed with this code's
    import shutil

    changed = tmp_path / "changed"
    shutil.copytree(out, changed)
    meta = json.loads((changed / "campaign.json").read_text())
    (changed / "campaign.json").write_text(json.dumps({**meta, "code_hash": "0" * 16}))
    proc = _landsim("campaign", str(path), "--out", str(changed), "--resume")
    assert proc.returncode == 2 and "code changed" in proc.stderr, proc.stderr
    after = pq.read_table(out / "episodes.parquet")
    _same(_columns(after), _columns(pq.read_table(io.BytesIO(before))))  # the run_* columns too: nothing flew again


def test_search_runs_both_methods_on_the_same_budget(tmp_path):
    text = SMALL.replace('names = ["nominal", "crosswind"]', 'names = ["nominal"]')
    path = _write(tmp_path, text + textwrap.dedent(""))
    proc = _landsim("campaign", str(path), "--search", "8", "--workers", "2", "--out", str(tmp_path / "s"))
    assert proc.returncode == 0, proc.stderr[-3000:]
    result = json.loads((tmp_path / "s" / "search" / "search.json").read_text())
    trials = pq.read_table(tmp_path / "s" / "search" / "trials.parquet")
    uniform = pq.read_table(tmp_path / "s" / "search" / "uniform.parquet")
    assert trials.num_rows == uniform.num_rows == 8
    assert result["methods"]["search"]["worst_margin"] == pytest.approx(min(trials.column("margin").to_pylist()))
    assert result["methods"]["uniform"]["worst_margin"] == pytest.approx(min(uniform.column("margin").to_pylist()))


def test_listed_seeds_fly_the_episodes_landsim_run_flies(tmp_path):
    """``seeds = [...]`` without an envelope: the built-in scenario at those run
    seeds, the same flights as ``landsim run SCENARIO --seed K``."""
    spec = spec_from_dict({"seeds": [0, 3], "scenarios": {"names": ["crosswind"]}}, name="seeds")
    assert [(e.scenario, e.seed) for e in spec.episodes()] == [("crosswind", 0), ("crosswind", 3)]
    table = run_campaign(spec, tmp_path / "c", workers=2, progress=False, report=False).table
    proc = _landsim("run", "crosswind", "--seed", "3", "--camera", "off", "--out", str(tmp_path / "run"))
    assert proc.returncode == 0, proc.stderr[-2000:]
    td = json.loads((tmp_path / "run" / "summary.json").read_text())["touchdown"]
    row = table.to_pylist()[1]
    assert row["seed"] == 3 and td["along_m"] == pytest.approx(row["td_along_m"], abs=1e-3)
    assert td["sink_rate_mps"] == pytest.approx(row["td_sink_rate_mps"], abs=1e-3)
    with pytest.raises(CampaignSpecError, match="repeats a seed"):
        spec_from_dict({"seeds": [1, 1]}, name="bad")


def test_readme_holds_the_campaign_schema():
    from landsim.campaign.spec import schema_text

    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text(encoding="utf-8")
    assert schema_text() in readme, "README's campaign table is stale: paste `python -m landsim campaign --schema`"


def test_randomization_is_drawn_from_the_episode_and_kept_flyable(tmp_path):
    from landsim.campaign.episode import build_scenario

    spec = load_spec(_write(tmp_path, SMALL + '\n[randomization]\npreset = "mild"\nairspeed_mps = [-0.5, 0.5]\n'))
    eps = spec.episodes()
    a, b = build_scenario(spec, eps[0]), build_scenario(spec, eps[1])
    assert a == build_scenario(spec, eps[0])  # the same draws for the same episode
    assert a.approach.distance_m != b.approach.distance_m  # mild: +-50 m
    assert abs(a.approach.airspeed_mps - 14.0) <= 0.5 and abs(b.approach.airspeed_mps - 14.0) <= 0.5
    # the draws are on top of the envelope's value, not instead of it
    doc = spec.scenario_document(eps[0])
    assert abs(a.approach.height_offset_m - doc["approach"]["height_offset_m"]) <= 5.0
    with pytest.raises(CampaignSpecError, match="randomization"):
        load_spec(_write(tmp_path, SMALL + "\n[randomization]\nairspeed_mps = [-9.0, 0.5]\n", "bad.toml"))


def test_an_airframe_envelope_flies_and_its_rows_carry_the_drawn_values(tmp_path):
    """[envelope] over [airframe] and [atmosphere] keys, and the new
    Randomization fields in [randomization], on the truth loop."""
    from landsim.campaign.episode import build_scenario
    from landsim.scenario import load_scenario

    text = textwrap.dedent("""\
        name = "airframe"
        seed = 3
        episodes = 4

        [envelope]
        "airframe.mass_kg" = [3.8, 4.6]
        "airframe.drag_scale" = [1.0, 1.25]
        "atmosphere.isa_temperature_deviation_k" = [-10.0, 20.0]

        [randomization]
        lift_scale = [-0.05, 0.05]
        cg_offset_m = [-0.005, 0.005]

        [run]
        loop = "truth"
        """)
    spec = load_spec(_write(tmp_path, text))
    assert spec.randomization.lift_scale == (-0.05, 0.05)
    table = run_campaign(spec, tmp_path / "out", workers=2, progress=False, report=False).table
    rows = table.to_pylist()
    assert len(rows) == 4 and all(r["flown"] for r in rows), [r["reason"] for r in rows]
    for episode, row in zip(spec.episodes(), rows, strict=True):
        for key, value in episode.params.items():
            assert row[f"p.{key}"] == value
        assert 3.8 <= row["p.airframe.mass_kg"] <= 4.6 and -10.0 <= row["p.atmosphere.isa_temperature_deviation_k"] <= 20.0
        case = _write(tmp_path / "cases", row["scenario_toml"], f"case{row['index']}.toml")
        flown = load_scenario(case)  # the case file holds the envelope values and the draws
        assert flown.airframe.mass_kg == row["p.airframe.mass_kg"]
        assert flown.airframe.drag_scale == row["p.airframe.drag_scale"]
        assert flown.atmosphere.isa_temperature_deviation_k == row["p.atmosphere.isa_temperature_deviation_k"]
        assert 0.0 < abs(flown.airframe.lift_scale - 1.0) <= 0.05 and abs(flown.airframe.cg_offset_m) <= 0.005
        assert dataclasses.asdict(flown.airframe) == dataclasses.asdict(build_scenario(spec, episode).airframe)
    assert len({r["p.airframe.mass_kg"] for r in rows}) == 4
    # an airframe value outside the schema's range is refused naming the key and the range
    with pytest.raises(CampaignSpecError, match=r'"airframe.mass_kg".*between 3.4 and 5.0'):
        load_spec(_write(tmp_path, text.replace("[3.8, 4.6]", "[3.0, 4.6]"), "bad.toml"))


def test_cases_are_named_design_points_and_the_fault_matrix_holds_every_combination():
    """[cases.NAME] tables picked by the envelope key "case": each case's values are written into the
    episode's scenario (after [overrides], before the other envelope keys); unknown names are refused."""
    data = {
        "seeds": [0, 1],
        "envelope": {"case": {"values": ["calm", "gusty"]}, "approach.airspeed_mps": {"values": [15.0]}},
        "overrides": {"wind.gust_mps": 0.5, "wind.speed_mps": 1.0},
        "cases": {"calm": {}, "gusty": {"wind.gust_mps": 2.5, "approach.airspeed_mps": 13.0}},
        "sampling": {"method": "grid"},
        "report": {"group_by": ["case"]},
    }
    spec = spec_from_dict(data, name="cases")
    eps = spec.episodes()
    assert [(e.params["case"], e.seed) for e in eps] == [("calm", 0), ("calm", 1), ("gusty", 0), ("gusty", 1)]
    calm, gusty = spec.scenario_document(eps[0]), spec.scenario_document(eps[2])
    assert calm["wind"]["gust_mps"] == 0.5 and gusty["wind"]["gust_mps"] == 2.5  # the case over [overrides]
    assert gusty["wind"]["speed_mps"] == 1.0
    assert gusty["approach"]["airspeed_mps"] == 15.0  # the envelope over the case
    assert "case" not in gusty  # not a scenario key
    with pytest.raises(CampaignSpecError, match="'windy' is not a \\[cases\\] table"):
        spec_from_dict({**data, "envelope": {"case": {"values": ["windy"]}}}, name="bad")
    with pytest.raises(CampaignSpecError, match="not a scenario key"):
        spec_from_dict({**data, "cases": {"calm": {"wind.gusts": 1.0}, "gusty": {}}}, name="bad")
    with pytest.raises(CampaignSpecError, match='no envelope key "case"'):
        spec_from_dict({"cases": {"calm": {}}}, name="bad")
    # the fault campaign: the approach without faults, then 9 faults alone, 36 pairs and the combined
    # triple at each of three times, 10 seeds each
    fm = load_spec("faults-matrix")
    names = list(fm.cases)
    assert len(names) == 1 + 3 * (9 + 36 + 1) and fm.episode_count() == 10 * len(names)
    doc = fm.scenario_document(next(e for e in fm.episodes() if e.params["case"] == "gyro+wrong+cam_out@final"))
    f = doc["faults"]
    assert (f["imu_bias_step_time_s"], f["wrong_fix_time_s"], f["camera_outage_start_s"]) == (23.0, 24.0, 25.0)
    assert f["wrong_fix_count"] == 5 and f["gnss_outage_start_s"] == -1.0
    import importlib.util  # the committed spec is the generator's output

    gen = importlib.util.spec_from_file_location("make_faults_matrix", Path(fm.source).with_name("make_faults_matrix.py"))
    module = importlib.util.module_from_spec(gen)
    gen.loader.exec_module(module)
    assert Path(fm.source).read_text() == module.spec_text()
