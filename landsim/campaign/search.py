"""The failure search: an optimiser that hunts for the envelope's worst
landing, against uniform sampling with the same budget.

A campaign estimates how often the controller fails over its envelope; the
search asks where it fails worst. An Optuna study (TPE, multivariate) picks
envelope values -- and the base scenario, when the spec has several -- to
*minimise* the episode's landing margin (:meth:`SuccessBounds.margin
<landsim.judge.SuccessBounds.margin>`: 1 at the aim point, 0 on a bound,
negative outside, -1 for a flight that never touched down). The same number
of uniform draws over the same envelope is the baseline: a search that finds
no worse case than uniform sampling has not earned its keep.

What the optimiser is told:

* a flown episode: its margin;
* an ``error`` row (an exception while flying, a worker that died), whose
  margin is ``-inf``: :data:`ERROR_MARGIN` (the row keeps ``-inf``). It is a
  failure and counts as one;
* an episode that was not flown (``unflyable``, ``trim-failed``): the trial
  is told *failed* (TPE then ignores it). The scenario could not be flown at
  all, which says nothing about the controller: not a failure, never the worst.

Parallel: trials are asked in batches of the backend's worker count, the
batch is flown through one backend (rows come back in completion order and
are matched by index), then told. Optuna's constant liar keeps the trials of a
batch apart.

Seeds and determinism: search trial ``k`` is episode ``k`` of the search
seed ``spec.seed + SEARCH_SEED_OFFSET`` (run seed ``episode_seed(search seed,
k)``); uniform draw ``k`` is episode ``k`` of the uniform seed ``spec.seed +
UNIFORM_SEED_OFFSET``, whose design is drawn from that seed too. Neither
repeats the campaign's own episodes (seed ``spec.seed``). The TPE sampler's
seed derives from the search seed. The same spec, ``n_trials`` and worker
count give the same trials and the same results: the proposals depend on the
batch size (what was told before each batch), so pass ``workers`` explicitly
to reproduce a search on another machine (the default is the machine's CPU
count). The uniform baseline does not depend on the worker count.

Output (``OUT/search/``)::

    trials.parquet       the search's rows (the campaign store's schema), by trial number
    uniform.parquet      the baseline's rows
    search.json          the summary (what :func:`search_failures` returns)
    search.md            the same, for people, with the plot
    search.png           best-so-far margin vs trial number, both methods
    worst-search.toml    the search's worst case as a scenario file, with the command that flies it
    worst-uniform.toml   the baseline's worst case
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import time
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from landsim.campaign.backends import make_backend
from landsim.campaign.episode import NOT_FLOWN, param_column, reproduce_command
from landsim.campaign.spec import CampaignSpec, Episode, _design, episode_seed
from landsim.campaign.store import schema
from landsim.fileio import atomic_path, write_atomic

__all__ = ["ERROR_MARGIN", "SEARCH_SEED_OFFSET", "UNIFORM_SEED_OFFSET", "METHODS", "search_failures",
           "format_search", "search_seeds"]

#: The search's episodes derive from ``spec.seed + SEARCH_SEED_OFFSET``, the
#: uniform baseline's from ``spec.seed + UNIFORM_SEED_OFFSET``: both differ
#: from the campaign's own seed, so neither repeats its episodes.
SEARCH_SEED_OFFSET = 1_000_003
UNIFORM_SEED_OFFSET = 2_000_003
#: What the optimiser is told for an ``error`` row (margin ``-inf``); also its
#: value in the best-so-far curve: below what flown episodes reach (a never-touched-down
#: flight is -1, a crash at 5 m/s of sink with the 1 m/s bound -4).
ERROR_MARGIN = -10.0
#: The two methods, as keys of the result's ``methods``.
METHODS = ("search", "uniform")
_LABEL = {"search": "TPE search", "uniform": "uniform"}
_TD_KEYS = ("time_s", "along_m", "across_m", "sink_rate_mps", "groundspeed_mps", "airspeed_mps",
            "pitch_deg", "roll_deg", "yaw_deg")


def search_seeds(spec: CampaignSpec) -> dict[str, int]:
    """The seeds of a failure search of ``spec``: ``search`` and ``uniform``
    (the episode seeds derive from them, see :func:`episode_seed`) and the
    TPE ``sampler`` seed (32 bits, from the search seed)."""
    s = int(spec.seed) + SEARCH_SEED_OFFSET
    u = int(spec.seed) + UNIFORM_SEED_OFFSET
    sampler = int(np.random.SeedSequence(entropy=s, spawn_key=(2**32 - 3,)).generate_state(1, np.uint32)[0])
    return {"search": s, "uniform": u, "sampler": sampler}


# ---------------------------------------------------------------- the search
def _objective(row: dict[str, Any]) -> float | None:
    """What the optimiser is told for ``row``: None for an episode not flown."""
    if not row["flown"] or row["outcome"] in NOT_FLOWN:
        return None
    m = float(row["margin"])
    return m if math.isfinite(m) else ERROR_MARGIN


def _suggest(trial, spec: CampaignSpec) -> tuple[str, dict[str, Any]]:
    """The trial's base scenario and envelope values."""
    if len(spec.scenarios) > 1:
        scenario = trial.suggest_categorical("scenario", list(spec.scenarios))
    else:
        scenario = spec.scenarios[0]
    params: dict[str, Any] = {}
    for r in spec.envelope:
        if r.is_set:
            params[r.key] = trial.suggest_categorical(r.key, list(r.values))
        elif r.integer:
            lo, hi = int(round(r.low)), int(round(r.high))
            params[r.key] = int(trial.suggest_int(r.key, lo, max(lo, hi)))
        else:
            params[r.key] = float(trial.suggest_float(r.key, float(r.low), float(r.high)))
    return scenario, params


def _fly_batch(engine, spec: CampaignSpec, episodes: list[Episode], bar) -> dict[int, dict[str, Any]]:
    """Fly ``episodes`` through ``engine``; their rows by index (all of them, once each)."""
    want = {e.index for e in episodes}
    rows: dict[int, dict[str, Any]] = {}
    for row in engine.run(spec, episodes):
        i = int(row["index"])
        if i not in want or i in rows:
            raise RuntimeError(f"the backend returned a row for episode {i} that it was not given or twice")
        rows[i] = row
        bar.update(1)
    missing = sorted(want - set(rows))
    if missing:
        raise RuntimeError(f"the backend returned no row for episodes {missing}")
    return rows


def _run_search(engine, spec: CampaignSpec, n_trials: int, batch: int, seeds: dict[str, int], bar) -> tuple[list, dict]:
    import optuna
    from optuna.trial import TrialState

    n_startup = max(1, min(10, n_trials // 4))
    sampler_info = {"sampler": "TPESampler", "multivariate": True, "constant_liar": True,
                    "n_startup_trials": n_startup, "seed": seeds["sampler"], "batch": batch}
    rows: list[dict[str, Any]] = []
    verbosity = optuna.logging.get_verbosity()
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
            sampler = optuna.samplers.TPESampler(seed=seeds["sampler"], multivariate=True, constant_liar=True,
                                                 n_startup_trials=n_startup)
            study = optuna.create_study(direction="minimize", sampler=sampler, study_name=f"{spec.name}-failures")
            worst = math.inf
            while len(rows) < n_trials:
                trials, episodes = [], []
                for _ in range(min(batch, n_trials - len(rows))):
                    trial = study.ask()
                    scenario, params = _suggest(trial, spec)
                    k = trial.number
                    trials.append(trial)
                    episodes.append(Episode(index=k, scenario=scenario, params=params,
                                            seed=episode_seed(seeds["search"], k)))
                flown = _fly_batch(engine, spec, episodes, bar)
                for trial in trials:
                    row = flown[trial.number]
                    value = _objective(row)
                    if value is None:
                        study.tell(trial, state=TrialState.FAIL)
                    else:
                        study.tell(trial, value)
                        worst = min(worst, value)
                    rows.append(row)
                if math.isfinite(worst):
                    bar.set_postfix_str(f"search worst {worst:+.3f}", refresh=False)
    finally:
        optuna.logging.set_verbosity(verbosity)
    return rows, sampler_info


def _uniform_episodes(spec: CampaignSpec, n_trials: int, seed: int) -> list[Episode]:
    """``n_trials`` uniform draws over the envelope (and the base scenarios), from ``seed``."""
    points = _design(dataclasses.replace(spec, method="uniform", episodes_per_point=n_trials, seed=seed))
    if len(spec.scenarios) > 1:
        rng = np.random.default_rng(np.random.SeedSequence(entropy=seed, spawn_key=(2**32 - 2,)))
        names = [spec.scenarios[int(i)] for i in rng.integers(len(spec.scenarios), size=n_trials)]
    else:
        names = [spec.scenarios[0]] * n_trials
    return [Episode(index=k, scenario=names[k], params=points[k], seed=episode_seed(seed, k)) for k in range(n_trials)]


# ------------------------------------------------------------------- summary
def _num(v: Any) -> Any:
    """``v`` for JSON: non-finite floats as None."""
    if isinstance(v, (float, np.floating)):
        v = float(v)
        return v if math.isfinite(v) else None
    if isinstance(v, np.integer):
        return int(v)
    return v


def _summary(spec: CampaignSpec, rows: list[dict[str, Any]], method: str, folder: Path, wall_s: float) -> dict[str, Any]:
    """A method's figures (its worst case file written into ``folder``)."""
    values = [_objective(r) for r in rows]
    flown = [i for i, v in enumerate(values) if v is not None]
    fails = [i for i in flown if values[i] < 0.0]
    curve: list[float | None] = []
    best = None
    for v in values:
        if v is not None:
            best = v if best is None else min(best, v)
        curve.append(best)
    out: dict[str, Any] = {
        "trials": len(rows),
        "flown": len(flown),
        "not_flown": len(rows) - len(flown),
        "errors": sum(1 for r in rows if r["outcome"] == "error"),
        "failures": len(fails),
        "trials_to_first_failure": fails[0] + 1 if fails else None,
        "worst_margin": None,
        "best_so_far": curve,
        "wall_s": round(wall_s, 3),
        "worst": None,
    }
    if not flown:
        return out
    k = min(flown, key=lambda i: (values[i], i))
    row = rows[k]
    out["worst_margin"] = _num(row["margin"]) if row["outcome"] != "error" else ERROR_MARGIN
    case = folder / f"worst-{method}.toml"
    command = reproduce_command(spec, str(case), int(row["seed"]))
    what = f"trial {row['index']}" if method == "search" else f"uniform draw {row['index']}"
    head = (f"# failure search of campaign {spec.name!r}: the worst of {len(rows)} {_LABEL[method]} episodes, {what}, "
            f"margin {float(row['margin']):+.4f} ({row['outcome']})\n# reproduce: {command}\n")
    write_atomic(case, (head + row["scenario_toml"]).encode())
    out["worst"] = {
        "index": int(row["index"]),
        "scenario": row["scenario"],
        "seed": int(row["seed"]),
        "params": {r.key: _num(row.get(param_column(r.key))) for r in spec.envelope},
        "outcome": row["outcome"],
        "reason": row["reason"],
        "margin": _num(row["margin"]),
        "success": bool(row["success"]),
        "touchdown": {k2: _num(row.get(f"td_{k2}")) for k2 in _TD_KEYS},
        "flight_time_s": _num(row.get("flight_time_s")),
        "case_file": str(case),
        "command": command,
    }
    return out


def _plot(result: dict[str, Any], path: Path) -> None:
    from matplotlib.figure import Figure

    fig = Figure(figsize=(7.0, 4.0), dpi=110)
    ax = fig.add_subplot(1, 1, 1)
    for method, style in zip(METHODS, ("-", "--")):
        curve = result["methods"][method]["best_so_far"]
        x = [i + 1 for i, v in enumerate(curve) if v is not None]
        y = [v for v in curve if v is not None]
        if x:
            ax.step(x, y, style, where="post", label=_LABEL[method])
    ax.axhline(0.0, color="0.4", linewidth=0.8)
    ax.set_xlabel("trial")
    ax.set_ylabel(f"best-so-far margin (error = {ERROR_MARGIN:g})")
    ax.set_title(f"failure search: {result['name']}")
    ax.legend(loc="upper right")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png")


def _fmt(v: Any, spec: str = "+.4f") -> str:
    if v is None:
        return "-"
    if isinstance(v, float):
        return format(v, spec)
    return str(v)


def _margin(worst: dict[str, Any]) -> str:
    """A worst case's margin as text (an error row has none: -inf)."""
    return "-inf (error)" if worst["margin"] is None else _fmt(worst["margin"])


def _markdown(result: dict[str, Any]) -> str:
    m = result["methods"]
    lines = [
        f"# Failure search: {result['name']}",
        "",
        f"{result['n_trials']} TPE trials against {result['n_trials']} uniform draws over the same envelope "
        f"({', '.join(result['envelope'])}{'; and the base scenario' if len(result['scenarios']) > 1 else ''}), "
        f"minimising the landing margin (0 on a bound, negative outside, -1 no touchdown). "
        f"Backend {result['backend']}, batches of {result['batch']}, {result['wall_s']:.1f} s. "
        f"Seeds: search {result['seeds']['search']}, uniform {result['seeds']['uniform']} "
        f"(spec seed {result['spec_seed']}, spec {result['spec_hash']}).",
        "",
        "| method | worst margin | worst at | failures (margin < 0) | trials to first failure | flown | not flown | errors |",
        "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: |",
    ]
    for method in METHODS:
        s = m[method]
        at = s["worst"]["index"] if s["worst"] else None
        lines.append(f"| {_LABEL[method]} | {_fmt(s['worst_margin'])} | {_fmt(at)} | {s['failures']} | "
                     f"{_fmt(s['trials_to_first_failure'])} | {s['flown']} | {s['not_flown']} | {s['errors']} |")
    lines += ["", "![best-so-far margin](search.png)", ""]
    for method in METHODS:
        w = m[method]["worst"]
        lines.append(f"## Worst case, {_LABEL[method]}")
        lines.append("")
        if w is None:
            lines += ["No episode was flown.", ""]
            continue
        lines.append(f"Episode {w['index']} ({w['scenario']}, seed {w['seed']}): **{w['outcome']}**, margin "
                     f"{_margin(w)}" + (f" -- {w['reason']}" if w["reason"] else ""))
        lines += ["", "| | |", "| --- | ---: |"]
        lines += [f"| `{k}` | {_fmt(v, '.3f')} |" for k, v in w["params"].items()]
        lines += [f"| touchdown {k} | {_fmt(v, '.3f')} |" for k, v in w["touchdown"].items() if v is not None]
        lines += ["", f"Case file `{Path(w['case_file']).name}`:", "", "```", w["command"], "```", ""]
    return "\n".join(lines)


# ---------------------------------------------------------------- the driver
def search_failures(spec: CampaignSpec, n_trials: int, out: str | os.PathLike, *, workers: int | None = None,
                    backend: str = "local", address: str | None = None, progress: bool = True) -> dict[str, Any]:
    """Search ``spec``'s envelope for its worst landing with ``n_trials`` TPE
    trials, fly ``n_trials`` uniform draws as the baseline, and write
    ``OUT/search/`` (see the module docstring). Returns what ``search.json``
    holds.

    Deterministic: the same spec, ``n_trials`` and worker count (the batch
    size; TPE's proposals depend on it) give the same trials and results,
    whatever the backend. The uniform baseline depends on the spec and
    ``n_trials`` only.

    Raises:
        ValueError: the spec has no ``[envelope]``, a bad ``n_trials``, backend
            or worker count.
        RuntimeError: Ray is missing for ``backend="ray"``; the workers cannot start.
    """
    if not spec.envelope:
        raise ValueError("the failure search needs an [envelope] to search over")
    if isinstance(n_trials, bool) or not isinstance(n_trials, int) or n_trials < 1:
        raise ValueError(f"n_trials = {n_trials!r}: give a positive number of trials")
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
        raise ValueError(f"--workers {workers!r}: give a positive number of worker processes")
    from tqdm import tqdm

    folder = Path(out) / "search"
    seeds = search_seeds(spec)
    engine = make_backend(backend, workers=workers, address=address)
    batch = int(getattr(engine, "workers", None) or workers or os.cpu_count() or 1)
    folder.mkdir(parents=True, exist_ok=True)
    bar = tqdm(total=2 * n_trials, unit="ep", desc=f"{spec.name} search", disable=not progress or None,
               smoothing=0.05, dynamic_ncols=True)
    t0 = time.perf_counter()
    try:
        search_rows, sampler_info = _run_search(engine, spec, n_trials, batch, seeds, bar)
        t1 = time.perf_counter()
        bar.set_description_str(f"{spec.name} uniform", refresh=False)
        uniform = _uniform_episodes(spec, n_trials, seeds["uniform"])
        flown = _fly_batch(engine, spec, uniform, bar)
        uniform_rows = [flown[e.index] for e in uniform]
        t2 = time.perf_counter()
    finally:
        bar.close()
        engine.close()

    table_schema = schema(spec)
    for name, rows in (("trials", search_rows), ("uniform", uniform_rows)):
        table = pa.Table.from_pylist(rows, schema=table_schema)
        with atomic_path(folder / f"{name}.parquet") as tmp:
            pq.write_table(table, tmp)
    result: dict[str, Any] = {
        "name": spec.name,
        "spec_hash": spec.content_hash,
        "spec_seed": spec.seed,
        "n_trials": n_trials,
        "backend": engine.name,
        "batch": batch,
        "seeds": seeds,
        "optimizer": sampler_info,
        "envelope": [r.key for r in spec.envelope],
        "scenarios": list(spec.scenarios),
        "error_margin": ERROR_MARGIN,
        "wall_s": round(t2 - t0, 3),
        "methods": {
            "search": _summary(spec, search_rows, "search", folder, t1 - t0),
            "uniform": _summary(spec, uniform_rows, "uniform", folder, t2 - t1),
        },
        "files": {k: str(folder / v) for k, v in (
            ("trials", "trials.parquet"), ("uniform", "uniform.parquet"), ("json", "search.json"),
            ("markdown", "search.md"), ("plot", "search.png"))},
    }
    for method in METHODS:  # a case file from an earlier search is not this search's worst
        if result["methods"][method]["worst"] is None and (folder / f"worst-{method}.toml").is_file():
            (folder / f"worst-{method}.toml").unlink()
    _plot(result, folder / "search.png")
    write_atomic(folder / "search.md", (_markdown(result) + "\n").encode())
    write_atomic(folder / "search.json", (json.dumps(result, indent=2, allow_nan=False) + "\n").encode())
    return result


def format_search(result: dict[str, Any]) -> str:
    """A few terminal lines: the worst case of each method and the command that flies the worse one."""
    lines = [f"failure search {result['name']!r}: {result['n_trials']} trials per method, {result['backend']} "
             f"backend, batches of {result['batch']}, {result['wall_s']:.1f} s"]
    worst_method, worst_value = None, math.inf
    for method in METHODS:
        s = result["methods"][method]
        w = s["worst"]
        if w is None:
            lines.append(f"  {_LABEL[method]:>10}: nothing flown ({s['not_flown']} not flyable)")
            continue
        first = (f"first at trial {s['trials_to_first_failure']}" if s["trials_to_first_failure"] else "none")
        lines.append(f"  {_LABEL[method]:>10}: worst margin {_margin(w)} ({w['outcome']}, episode {w['index']}, "
                     f"{w['scenario']}); {s['failures']} failures of {s['flown']} flown, {first}")
        value = s["worst_margin"] if s["worst_margin"] is not None else ERROR_MARGIN
        if value < worst_value:
            worst_method, worst_value = method, value
    if worst_method is not None:
        w = result["methods"][worst_method]["worst"]
        lines.append(f"  worst case ({_LABEL[worst_method]}): " + ", ".join(
            f"{k} = {_fmt(v, '.3f')}" for k, v in w["params"].items()))
        lines.append(f"  fly it: {w['command']}")
    lines.append(f"  report: {result['files']['markdown']}")
    return "\n".join(lines)
