"""One campaign episode, flown from its spec and index into one result row.

This is all a worker runs, whatever the backend: build the episode's scenario
(base + overrides + envelope values, then the randomisation drawn from the
episode's own stream), fly it with the campaign's controller on the
campaign's loop, and return a flat row (:data:`COLUMNS`). A scenario the
schema refuses (``unflyable``) or that cannot be trimmed (``trim-failed``)
is a row too, marked not flown (its ``margin`` is NaN); an exception while
flying is an ``error`` row, counted as flown and failed (``margin`` -inf),
with the exception in ``reason``.

Columns whose names start with ``run_`` describe the run (wall time, worker,
attempts) and are the only ones that may differ between two runs of the same
spec: everything else is a function of the spec and the index.
"""

from __future__ import annotations

import functools
import hashlib
import math
import os
import platform
import shlex
import time
from pathlib import Path
from typing import Any

from landsim.version import __version__
from landsim.campaign.spec import CampaignSpec, Episode
from landsim.judge import PROJECT_BOUNDS
from landsim.rng import make_rng
from landsim.scenario import Scenario, ScenarioError, scenario_data, scenario_from_dict, scenario_toml

__all__ = ["COLUMNS", "NOT_FLOWN", "build_scenario", "fly", "param_column", "reproduce_command"]

#: Outcomes of episodes that were not flown (excluded from success rates, listed in the report).
NOT_FLOWN = ("unflyable", "trim-failed")

_NAN = float("nan")
_TD = ("time_s", "along_m", "across_m", "sink_rate_mps", "groundspeed_mps", "airspeed_mps", "pitch_deg", "roll_deg", "yaw_deg")
_ANGLES = ("roll", "pitch", "yaw")

#: The fixed columns of a result row, with their types (``p.KEY`` columns for
#: the envelope's values come between ``seed`` and ``outcome``).
COLUMNS: dict[str, str] = {
    "index": "int64",
    "scenario": "string",
    "seed": "int64",
    "outcome": "string",
    "reason": "string",
    "flown": "bool",
    "success": "bool",
    "success_project": "bool",
    "margin": "float64",
    **{f"td_{k}": "float64" for k in _TD},
    "flight_time_s": "float64",
    "est_fixes": "int64",
    "est_fixes_accepted": "int64",
    "est_first_accepted_s": "float64",
    **{f"est_{src}_{a}_rms_deg": "float64" for src in ("fused", "vision") for a in _ANGLES},
    **{f"est_fused_{a}_max_deg": "float64" for a in _ANGLES},
    "est_nees_attitude": "float64",
    "est_wrong_fixes": "int64",  #: injected wrong vision fixes
    "est_wrong_fixes_accepted": "int64",  #: ... of them the filter accepted
    "est_attitude_error_max_vision_deg": "float64",  #: largest fused attitude error from the first accepted fix on
    "est_within_3_sigma": "float64",  #: fraction of control steps with the attitude error within 3 sigma per axis
    "scenario_toml": "string",
    "landsim_version": "string",
    "spec_hash": "string",
    "code_hash": "string",
    "run_wall_s": "float64",
    "run_worker": "string",
    "run_attempts": "int64",
}

_CONTROLLERS: dict[str, Any] = {}
_NULL_IF_NO_ESTIMATE = ("est_fixes", "est_fixes_accepted")
#: campaign modules that never change a row: they read rows, or decide where and when episodes fly, not what they give
_READERS = ("report", "compare", "search", "cli", "backends", "store", "run")


@functools.lru_cache(maxsize=1)
def code_hash() -> str:
    """SHA-256 (hex, 16 digits) of the code and data that fly an episode: every
    ``.py`` of the landsim package but the campaign modules that never change
    a row (:data:`_READERS`: the report, comparison, search and command line
    read rows; the backends, store and driver decide where and when an
    episode flies, and its row is the same wherever it flies), the aircraft,
    the targets and the controller files in ``policies/``. Two campaigns with
    the same spec hash and code hash give the same rows; ``--resume`` refuses
    to mix two."""
    from landsim.paths import aircraft_dir, policies_dir, targets_dir

    package = Path(__file__).resolve().parents[1]
    h = hashlib.sha256()
    for root, pattern in ((package, "**/*.py"), (aircraft_dir(), "**/*"), (targets_dir(), "**/*"), (policies_dir(), "*.py")):
        for f in sorted(p for p in root.glob(pattern) if p.is_file() and "__pycache__" not in p.parts):
            if root == package and f.parent.name == "campaign" and f.stem in _READERS:
                continue
            h.update(f.relative_to(root).as_posix().encode() + b"\0" + f.read_bytes())
    return h.hexdigest()[:16]


def param_column(key: str) -> str:
    """The row column of envelope key ``key``."""
    return f"p.{key}"


def build_scenario(spec: CampaignSpec, episode: Episode) -> Scenario:
    """The episode's scenario, validated (raises :class:`ScenarioError` if it cannot be flown)."""
    doc = spec.scenario_document(episode)
    name = spec.base_data[episode.scenario]["name"]
    scenario = scenario_from_dict(doc, name=name)
    r = spec.randomization
    if r != type(r)():  # the default changes nothing: no draws
        scenario = r.apply(scenario, make_rng(episode.seed, "randomization"))
        scenario = scenario_from_dict(scenario_data(scenario), name=name)  # the draws must give a flyable start too
    return scenario


def reproduce_command(spec: CampaignSpec, path: str, seed: int) -> str:
    """The ``landsim run`` command that flies a case file as the campaign did."""
    loop = {"truth": "--camera off", "fast": "--estimate --camera frames", "rendered": "--estimate --camera render"}[spec.loop]
    return f"python -m landsim run {shlex.quote(str(path))} --seed {seed} {loop} --controller {shlex.quote(spec.controller)}"


def _controller(spec: CampaignSpec):
    from landsim.controllers import load_controller

    if spec.controller not in _CONTROLLERS:
        _CONTROLLERS[spec.controller] = load_controller(spec.controller)
    return _CONTROLLERS[spec.controller]


def _estimation(sim) -> dict[str, Any]:
    from landsim.io.report import estimation_report

    e = estimation_report(sim)
    out: dict[str, Any] = {}
    if not e:
        return out
    out["est_fixes"], out["est_fixes_accepted"] = e["vision_fixes"], e["vision_fixes_accepted"]
    out["est_wrong_fixes"], out["est_wrong_fixes_accepted"] = e["wrong_fixes"]["injected"], e["wrong_fixes"]["accepted"]
    m = e["monitor"]
    out["est_attitude_error_max_vision_deg"] = _NAN if m["attitude_error_max_vision_deg"] is None else m["attitude_error_max_vision_deg"]
    out["est_within_3_sigma"] = _NAN if m["within_3_sigma_fraction"] is None else m["within_3_sigma_fraction"]
    if "attitude_error" not in e:
        return out
    out["est_first_accepted_s"] = e["acquisition"]["first_accepted_s"]
    a = e["attitude_error"]
    for src in ("fused", "vision"):
        for ang in _ANGLES:
            out[f"est_{src}_{ang}_rms_deg"] = a[src][ang]["rms_deg"]
    for ang in _ANGLES:
        out[f"est_fused_{ang}_max_deg"] = a["fused"][ang]["max_deg"]
    out["est_nees_attitude"] = e["consistency"]["nees_attitude_mean"]
    return out


def _blank(spec: CampaignSpec, episode: Episode) -> dict[str, Any]:
    row: dict[str, Any] = {k: (_NAN if t == "float64" else 0 if t == "int64" else False if t == "bool" else "")
                           for k, t in COLUMNS.items()}
    row.update({k: None for k in _NULL_IF_NO_ESTIMATE})  # null, not 0, when there was no camera
    row.update(index=episode.index, scenario=episode.scenario, seed=episode.seed,
               landsim_version=__version__, spec_hash=spec.content_hash, code_hash=code_hash(), run_attempts=1,
               run_worker=f"{platform.node()}:{os.getpid()}")
    for key, value in episode.params.items():
        row[param_column(key)] = value
    return row


def fly(spec: CampaignSpec, episode: Episode) -> dict[str, Any]:
    """Fly one episode; returns its row (never raises for a failure of the episode itself)."""
    from landsim.sim import Simulation
    from landsim.world.dynamics import TrimError

    t0 = time.perf_counter()
    row = _blank(spec, episode)
    try:
        scenario = build_scenario(spec, episode)
    except ScenarioError as exc:
        row.update(outcome="unflyable", reason=str(exc), run_wall_s=time.perf_counter() - t0)
        return row
    row["scenario_toml"] = scenario_toml(
        scenario, comment=f"campaign {spec.name!r} (spec {spec.content_hash}), episode {episode.index}")
    sim = Simulation(scenario, seed=episode.seed, navigation=spec.navigation, camera=spec.camera)
    try:
        try:
            sim.reset()
        except TrimError as exc:
            row.update(outcome="trim-failed", reason=str(exc))
            return row
        row["flown"] = True
        try:
            sim.run(_controller(spec), reset=False)
        except Exception as exc:  # noqa: BLE001 - a failure of this episode, reported in its row
            sim.interrupt(f"stopped by an error: {type(exc).__name__}: {exc}")
            row.update(outcome="error", reason=f"{type(exc).__name__}: {exc}", margin=-math.inf)
            return row
        _judge(spec, sim, row)
        if spec.navigation == "estimate":
            row.update(_estimation(sim))
        return row
    finally:
        sim.close()
        row["run_wall_s"] = time.perf_counter() - t0


def _judge(spec: CampaignSpec, sim, row: dict[str, Any]) -> None:
    from landsim.judge import touchdown_record

    td = sim.touchdown()
    rec = touchdown_record(td) if td is not None else None
    outcome = sim.outcome.value
    row.update(outcome=outcome, reason=sim.reason, flight_time_s=float(sim.logged()["t_s"][-1]),
               success=spec.bounds.contains(outcome, rec), success_project=PROJECT_BOUNDS.contains(outcome, rec),
               margin=spec.bounds.margin(outcome, rec))
    if rec is not None:
        for k in _TD:
            row[f"td_{k}"] = float(rec[k])
