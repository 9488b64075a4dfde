"""Campaign specs: a TOML file, validated into a :class:`CampaignSpec`, and
the list of episodes it stands for.

A campaign flies one controller over many episodes: base scenarios, an
envelope of scenario values sampled by a design (grid, uniform, Latin
hypercube), seeds, optional per-episode randomisation, fixed overrides and
faults, on one loop (truth, fast estimate, rendered estimate), judged against
success bounds and reported by groups. :data:`SCHEMA` is the single source of
the keys: the loader, its error messages and the README table
(:func:`schema_text`) are made from it.

Determinism: the design is drawn from the campaign seed alone, and each
episode's run seed derives from the campaign seed and the episode's index
only (:func:`episode_seed`), so the episodes -- and their results -- are the
same whatever the backend, the worker count or the order they are flown in.
"""

from __future__ import annotations

import copy
import dataclasses
import difflib
import functools
import hashlib
import itertools
import json
import math
import sys
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

from landsim.judge import PROJECT_BOUNDS, SuccessBounds
from landsim.paths import campaigns_dir
from landsim.profiles import PROFILE_NAMES
from landsim.randomization import Randomization
from landsim.scenario import (
    SECTIONS,
    ScenarioError,
    builtin_scenarios,
    load_scenario,
    scenario_data,
)

__all__ = [
    "CampaignSpecError",
    "CampaignSpec",
    "Episode",
    "LOOPS",
    "SAMPLING_METHODS",
    "SENSING_PROFILES",
    "VIRTUAL_KEYS",
    "load_spec",
    "spec_from_dict",
    "spec_from_text",
    "builtin_campaigns",
    "episode_seed",
    "schema_text",
]


class CampaignSpecError(ValueError):
    """A campaign spec that cannot be used; the message names the key and the fix."""


#: loop name -> (Simulation navigation, camera) and what it means
LOOPS = {
    "truth": ("truth", "off", "the controller flies on the true state; no sensors"),
    "fast": ("estimate", "frames", "the filter's estimate, vision fixes from the fast mode (no rendering)"),
    "rendered": ("estimate", "render", "the filter's estimate, vision fixes from rendered images"),
}
SAMPLING_METHODS = ("grid", "uniform", "lhs")
#: The camera error profiles (landsim.profiles): ``[run] sensing`` sets the
#: profile of every episode; a base scenario's other ``[camera_errors]`` keys,
#: and ``camera_errors.*`` overrides and envelope keys, still override it.
SENSING_PROFILES = PROFILE_NAMES
#: Envelope keys that are not scenario keys: the steady wind as components
#: relative to the runway (+ headwind / + crosswind from the right), turned
#: into ``wind.speed_mps`` and ``wind.from_deg`` for the episode's runway heading.
VIRTUAL_KEYS = {
    "wind.headwind_mps": ("m/s", "steady headwind component (negative: tailwind)", -25.0, 25.0),
    "wind.crosswind_mps": ("m/s", "steady crosswind component, + from the right of the landing direction", -25.0, 25.0),
}


def _key(default, kind: str, doc: str, **extra) -> dict[str, Any]:
    return {"default": default, "type": kind, "doc": doc, **extra}


#: The spec's keys: top level and tables. ``"..."`` keys are free (scenario keys).
SCHEMA: dict[str, dict[str, dict[str, Any]]] = {
    "": {
        "name": _key(None, "string", "campaign name (default: the file name)"),
        "description": _key("", "string", "one line for the report"),
        "seed": _key(0, "integer", "campaign seed: the design and every episode's run seed derive from it"),
        "episodes": _key(20, "integer", "uniform / lhs: envelope draws per scenario; grid (or no envelope): seeds per grid point"),
        "seeds": _key(None, "list of integers",
                      "explicit run seeds (as `landsim run --seed`): every point of the design is flown once with each; "
                      "with grid or no envelope it replaces `episodes`"),
    },
    "scenarios": {
        "names": _key(["nominal"], "list of strings",
                      "base scenarios: built-in names or .toml paths (relative to the spec file)"),
    },
    "envelope": {
        "...": _key(None, "range or table",
                    'scenario key "section.key" = [low, high] (a range), or = {values = [...]} (a set); '
                    f"also {', '.join(VIRTUAL_KEYS)}"),
    },
    "cases": {
        "...": _key(None, "table",
                    '[cases.NAME] with "section.key" = value lines: a named design point (several faults together, '
                    'say); the envelope key "case" = {values = ["NAME", ...]} flies them (values written in after '
                    "[overrides] and before the other envelope keys)"),
    },
    "sampling": {
        "method": _key("uniform", "string", "how the envelope is sampled", choices=SAMPLING_METHODS),
        "grid_points": _key(3, "integer", "grid: evenly spaced values per range (ends included)", lo=2, hi=101),
    },
    "overrides": {
        "...": _key(None, "value", 'scenario key "section.key" = value, applied to every episode'),
    },
    "faults": {
        "...": _key(None, "value", "a key of the scenario's [faults] = value, for every episode (as overrides)"),
    },
    "randomization": {
        "preset": _key("none", "string", "a preset: mild is landsim.randomization.Randomization.mild()",
                       choices=("none", "mild")),
        "...": _key(None, "[low, high]", "a Randomization field: offsets drawn per episode on top of the design"),
    },
    "run": {
        "loop": _key("truth", "string", "what the controller flies on", choices=tuple(LOOPS)),
        "controller": _key("baseline", "string", "name in policies/, a .py or a saved policy .zip (relative to the spec file)"),
        "sensing": _key("ideal", "string", "sensing error profile", choices=SENSING_PROFILES),
    },
    "bounds": {
        "along_m": _key(PROJECT_BOUNDS.along_m, "number", "largest touchdown distance along the runway from the aim point (either side), m"),
        "across_m": _key(PROJECT_BOUNDS.across_m, "number", "largest touchdown distance from the centre line (either side), m"),
        "sink_rate_mps": _key(PROJECT_BOUNDS.sink_rate_mps, "number", "largest sink rate at touchdown, m/s"),
    },
    "report": {
        "group_by": _key([], "list of strings", '"scenario" and/or envelope keys; ranges are split into bins'),
        "bins": _key(4, "integer", "bins per range in a group", lo=1, hi=50),
        "worst": _key(10, "integer", "worst cases listed, each with a scenario file that reproduces it", lo=0, hi=1000),
    },
}


@dataclass(frozen=True)
class Range:
    """An envelope dimension: a closed interval of numbers or a set of values."""

    key: str
    low: float | None = None
    high: float | None = None
    values: tuple | None = None
    integer: bool = False

    @property
    def is_set(self) -> bool:
        return self.values is not None

    def at(self, u: float) -> Any:
        """The value at the unit coordinate ``u`` in [0, 1)."""
        if self.values is not None:
            return self.values[min(int(u * len(self.values)), len(self.values) - 1)]
        v = self.low + u * (self.high - self.low)
        return int(round(v)) if self.integer else float(v)

    def grid(self, points: int) -> list:
        if self.values is not None:
            return list(self.values)
        if self.integer:
            return sorted({int(round(v)) for v in np.linspace(self.low, self.high, points)})
        return [float(v) for v in np.linspace(self.low, self.high, points)]


@dataclass(frozen=True)
class Episode:
    """One episode of a campaign: its index, base scenario, envelope values and run seed."""

    index: int
    scenario: str  #: the base scenario's name (as in the spec)
    params: dict[str, Any]  #: envelope key -> value
    seed: int


@dataclass(frozen=True)
class CampaignSpec:
    """A validated campaign spec (see :data:`SCHEMA`)."""

    name: str
    description: str
    seed: int
    episodes_per_point: int
    scenarios: tuple[str, ...]  #: as written in the spec
    base_data: dict[str, dict]  #: scenario name -> its TOML document (validated)
    envelope: tuple[Range, ...]
    method: str
    grid_points: int
    overrides: dict[str, Any]  #: "section.key" -> value
    randomization: Randomization
    loop: str
    controller: str  #: as resolved (a name in policies/ or an absolute path)
    sensing: str
    bounds: SuccessBounds
    group_by: tuple[str, ...]
    bins: int
    worst: int
    source: str = ""
    text: str = ""  #: the spec file's text
    seeds: tuple[int, ...] | None = None  #: explicit run seeds (else derived from the seed and the index)
    cases: dict = dataclasses.field(default_factory=dict)  #: [cases]: name -> {"section.key": value}

    @property
    def navigation(self) -> str:
        return LOOPS[self.loop][0]

    @property
    def camera(self) -> str:
        return LOOPS[self.loop][1]

    @functools.cached_property  # every row is stamped with it
    def content_hash(self) -> str:
        """SHA-256 (hex, 16 digits) of what decides the episodes and their
        results: the validated content, the base scenarios' documents and the
        controller file's bytes (a file edited between two runs is a different
        campaign); not the spec's comments or layout."""
        h = hashlib.sha256()
        doc = {
            "seed": self.seed, "episodes": self.episodes_per_point, "scenarios": list(self.scenarios),
            "base": self.base_data, "envelope": [dataclasses.asdict(r) for r in self.envelope],
            "method": self.method, "grid_points": self.grid_points, "overrides": self.overrides,
            "randomization": dataclasses.asdict(self.randomization), "loop": self.loop,
            "controller": Path(self.controller).name, "sensing": self.sensing,
            "bounds": dataclasses.asdict(self.bounds),
        }
        if self.seeds is not None:  # (absent otherwise, so that specs without seeds keep their hash)
            doc["seeds"] = list(self.seeds)
        if self.cases:  # (likewise)
            doc["cases"] = self.cases
        h.update(json.dumps(doc, sort_keys=True, default=list).encode())
        path = Path(self.controller)
        if path.suffix not in (".py", ".zip"):
            from landsim.paths import policies_dir

            path = policies_dir() / f"{self.controller}.py"
        if path.is_file():
            h.update(path.read_bytes())
        return h.hexdigest()[:16]

    def episodes(self) -> list[Episode]:
        """Every episode, in index order: per base scenario, per design point,
        per seed (the listed ``seeds``, else one derived from the campaign seed
        and the episode's index)."""
        if self.seeds is None:
            points = _design(self)
            out = [(s_name, params) for s_name in self.scenarios for params in points]
            return [Episode(index=i, scenario=s_name, params=params, seed=episode_seed(self.seed, i))
                    for i, (s_name, params) in enumerate(out)]
        repeated = self.method == "grid" or not self.envelope  # there `episodes` repeats each point: once here
        points = _design(dataclasses.replace(self, episodes_per_point=1) if repeated else self)
        out = [(s_name, params, k) for s_name in self.scenarios for params in points for k in self.seeds]
        return [Episode(index=i, scenario=s_name, params=params, seed=k) for i, (s_name, params, k) in enumerate(out)]

    def episode_count(self) -> int:
        return len(self.episodes())

    def scenario_document(self, episode: Episode) -> dict[str, Any]:
        """The base scenario's document with the overrides and the episode's
        envelope values written in (before randomisation); not yet validated."""
        data = copy.deepcopy(self.base_data[episode.scenario])
        params = dict(episode.params)
        case = self.cases.get(params.pop("case", None), {})
        values = {**self.overrides, **case, **params}
        wind = {k: values.pop(k) for k in list(values) if k in VIRTUAL_KEYS}
        for key, value in values.items():
            section, name = key.split(".", 1)
            data.setdefault(section, {})[name] = value
        if wind:
            head = float(wind.get("wind.headwind_mps", 0.0))
            cross = float(wind.get("wind.crosswind_mps", 0.0))
            heading = float(data.get("runway", {}).get("heading_deg", 0.0))
            data.setdefault("wind", {})["speed_mps"] = math.hypot(head, cross)
            data["wind"]["from_deg"] = (heading + math.degrees(math.atan2(cross, head))) % 360.0
        data["seed"] = episode.seed
        data.setdefault("camera_errors", {})["profile"] = self.sensing
        return data


def episode_seed(campaign_seed: int, index: int) -> int:
    """The run seed of episode ``index``: from the campaign seed and the index only (63 bits)."""
    state = np.random.SeedSequence(entropy=int(campaign_seed), spawn_key=(int(index),)).generate_state(2, np.uint32)
    return (int(state[0]) << 31) ^ int(state[1])


def _design(spec: CampaignSpec) -> list[dict[str, Any]]:
    """The envelope points, each a dict key -> value, drawn from the campaign seed."""
    dims = spec.envelope
    n = spec.episodes_per_point
    if not dims:
        return [{} for _ in range(n)]
    if spec.method == "grid":
        axes = [d.grid(spec.grid_points) for d in dims]
        return [dict(zip((d.key for d in dims), combo)) for combo in itertools.product(*axes) for _ in range(n)]
    rng = np.random.default_rng(np.random.SeedSequence(entropy=int(spec.seed), spawn_key=(2**32 - 1,)))
    if spec.method == "uniform":
        u = rng.random((n, len(dims)))
    else:  # Latin hypercube: each dimension's n strata hit once, independently permuted
        u = (np.stack([rng.permutation(n) for _ in dims], axis=1) + rng.random((n, len(dims)))) / n
    return [{d.key: d.at(float(u[i, j])) for j, d in enumerate(dims)} for i in range(n)]


# ---------------------------------------------------------------- validation
def _close(key: str, known) -> str:
    match = difflib.get_close_matches(key, list(known), n=1)
    return f"did you mean '{match[0]}'? " if match else ""


def _unknown(where: str, key: str, known) -> CampaignSpecError:
    return CampaignSpecError(f"unknown key '{key}' in {where}: {_close(key, known)}allowed keys are {', '.join(known)}")


def _scenario_fields() -> dict[str, dataclasses.Field]:
    return {f"{s}.{f.name}": f for s, cls in SECTIONS.items() for f in fields(cls)}


def _int(where: str, v: Any, lo: int, hi: int) -> int:
    if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
        raise CampaignSpecError(f"{where} = {v!r} must be an integer between {lo} and {hi}")
    return v


def _str(where: str, v: Any, choices=None) -> str:
    if not isinstance(v, str):
        raise CampaignSpecError(f"{where} = {v!r} must be a string")
    if choices is not None and v not in choices:
        raise CampaignSpecError(f"{where} = {v!r} is not allowed: use one of {', '.join(map(repr, choices))}")
    return v


def _number(where: str, v: Any) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise CampaignSpecError(f"{where} = {v!r} must be a finite number")
    return float(v)


def _check_scenario_value(where: str, key: str, value: Any) -> Any:
    """``value`` checked against the scenario schema's type and range for ``key``."""
    from landsim.scenario import _check_value

    try:
        return _check_value(where, _scenario_fields()[key], value)
    except ScenarioError as exc:
        raise CampaignSpecError(str(exc)) from None


def _scenario_key(where: str, key: str, *, virtual: bool = False) -> None:
    known = list(_scenario_fields()) + (list(VIRTUAL_KEYS) if virtual else [])
    if key not in known:
        raise CampaignSpecError(f"{where}: '{key}' is not a scenario key ({_close(key, known)}give \"section.key\" "
                                "as in `python -m landsim scenarios --schema`, e.g. \"wind.speed_mps\")")


def _range(key: str, value: Any, cases: dict | None = None) -> Range:
    where = f'[envelope] "{key}"'
    if key == "case":  # the named design points of [cases]
        vals = value.get("values") if isinstance(value, dict) and set(value) == {"values"} else None
        if not (isinstance(vals, list) and vals and all(isinstance(v, str) for v in vals)):
            raise CampaignSpecError(f'{where} = {value!r}: write "case" = {{values = ["NAME", ...]}} with names of [cases]')
        unknown = [v for v in vals if v not in (cases or {})]
        if unknown:
            names = list(cases or {})
            listed = ", ".join(names[:8]) + (f" and {len(names) - 8} more" if len(names) > 8 else "")
            raise CampaignSpecError(f"{where}: {unknown[0]!r} is not a [cases] table "
                                    f"({_close(unknown[0], names)}cases: {listed or 'none'})")
        if len(set(vals)) != len(vals):
            raise CampaignSpecError(f"{where}: values {vals!r} repeat")
        return Range(key=key, values=tuple(vals))
    _scenario_key("[envelope]", key, virtual=True)
    f = _scenario_fields().get(key)
    kind = float if f is None else (f.type if isinstance(f.type, type) else {"float": float, "int": int, "str": str}[f.type])
    if isinstance(value, dict):
        if set(value) != {"values"}:
            raise CampaignSpecError(f"{where} = {value!r}: a set is written {{values = [...]}}, nothing else")
        vals = value["values"]
        if not isinstance(vals, list) or not vals:
            raise CampaignSpecError(f"{where}: values must be a non-empty list")
        if f is not None:
            vals = [_check_scenario_value(f"{where} values", key, v) for v in vals]
        else:
            vals = [_number(f"{where} values", v) for v in vals]
        if len(set(vals)) != len(vals):
            raise CampaignSpecError(f"{where}: values {vals!r} repeat")
        return Range(key=key, values=tuple(vals))
    if kind is str:
        raise CampaignSpecError(f'{where} = {value!r}: a string key takes a set, e.g. "{key}" = {{values = ["a", "b"]}}')
    if not (isinstance(value, list) and len(value) == 2):
        raise CampaignSpecError(f"{where} = {value!r} must be [low, high] or {{values = [...]}}")
    lo, hi = (_number(where, v) for v in value)
    if lo > hi:
        raise CampaignSpecError(f"{where} = {value!r}: low must not exceed high")
    if f is not None:
        for v in (lo, hi):
            _check_scenario_value(where, key, int(v) if kind is int and float(v).is_integer() else v)
    else:
        u, doc, vlo, vhi = VIRTUAL_KEYS[key]
        if lo < vlo or hi > vhi:
            raise CampaignSpecError(f"{where} = {value!r} is out of range: it must be between {vlo} and {vhi} {u}")
    return Range(key=key, low=lo, high=hi, integer=kind is int)


def _table(data: dict, name: str) -> dict:
    t = data.get(name, {})
    if not isinstance(t, dict):
        raise CampaignSpecError(f"[{name}] must be a table (a `[{name}]` header followed by `key = value` lines)")
    return t


def _check_keys(where: str, table: dict, section: str) -> None:
    known = [k for k in SCHEMA[section] if k != "..."]
    for k in table:
        if k not in known:
            raise _unknown(where, k, known)


def _resolve(base: Path, text: str) -> Path:
    p = Path(text).expanduser()
    return p if p.is_absolute() else (base / p)


def spec_from_dict(data: dict[str, Any], *, name: str, source: str = "", text: str = "") -> CampaignSpec:
    """Validate a parsed TOML document into a :class:`CampaignSpec`; paths in
    it are relative to the folder of ``source`` (the current folder without one)."""
    base = Path(source).resolve().parent if source else Path.cwd()
    tables = [k for k in SCHEMA if k]
    for k, v in data.items():
        if k not in SCHEMA[""] and k not in tables:
            raise _unknown("the top level", k, list(SCHEMA[""]) + [f"[{t}]" for t in tables])
    nm = _str("name", data.get("name", name))
    desc = _str("description", data.get("description", ""))
    seed = _int("seed", data.get("seed", 0), 0, 2**63 - 1)
    n = _int("episodes", data.get("episodes", SCHEMA[""]["episodes"]["default"]), 1, 10_000_000)
    seeds = data.get("seeds")
    if seeds is not None:
        if not (isinstance(seeds, list) and seeds):
            raise CampaignSpecError(f"seeds = {seeds!r} must be a non-empty list of run seeds, e.g. seeds = [0, 1, 2]")
        for k in seeds:
            _int("seeds: each", k, 0, 2**63 - 1)
        if len(set(seeds)) != len(seeds):
            raise CampaignSpecError(f"seeds = {seeds!r} repeats a seed")
        seeds = tuple(seeds)

    sc = _table(data, "scenarios")
    _check_keys("[scenarios]", sc, "scenarios")
    names = sc.get("names", ["nominal"])
    if not isinstance(names, list) or not names or not all(isinstance(x, str) and x for x in names):
        raise CampaignSpecError(f"[scenarios] names = {names!r} must be a non-empty list of scenario names or paths")
    if len(set(names)) != len(names):
        raise CampaignSpecError(f"[scenarios] names = {names!r} repeats a scenario")
    base_data = {}
    builtins = builtin_scenarios()
    for s in names:
        is_path = s not in builtins and (s.endswith(".toml") or "/" in s or "\\" in s)
        ref = str(_resolve(base, s)) if is_path else s
        try:
            scenario = load_scenario(ref)
        except ScenarioError as exc:
            raise CampaignSpecError(f"[scenarios] names: '{s}': {exc}") from None
        base_data[s] = scenario_data(scenario)

    cases: dict[str, dict[str, Any]] = {}
    for cname, table in _table(data, "cases").items():
        if not isinstance(table, dict):
            raise CampaignSpecError(f"[cases] {cname} must be a table: [cases.{cname}] with \"section.key\" = value lines")
        cases[cname] = {}
        for k, v in table.items():
            _scenario_key(f"[cases.{cname}]", k)
            cases[cname][k] = _check_scenario_value(f'[cases.{cname}] "{k}"', k, v)
    env_t = _table(data, "envelope")
    envelope = tuple(_range(k, v, cases) for k, v in env_t.items())
    if cases and "case" not in env_t:
        raise CampaignSpecError('[cases] given but no envelope key "case": add "case" = {values = [...]} to [envelope]')
    if "wind.speed_mps" in env_t or "wind.from_deg" in env_t:
        clash = [k for k in VIRTUAL_KEYS if k in env_t]
        if clash:
            raise CampaignSpecError(f"[envelope] {clash[0]} and wind.speed_mps / wind.from_deg both set the wind: use one pair")

    samp = _table(data, "sampling")
    _check_keys("[sampling]", samp, "sampling")
    method = _str("[sampling] method", samp.get("method", "uniform"), SAMPLING_METHODS)
    points = _int("[sampling] grid_points", samp.get("grid_points", 3), 2, 101)
    if seeds is not None and "episodes" in data and (method == "grid" or not env_t):
        raise CampaignSpecError("give `seeds` or `episodes`, not both: with a grid (or no envelope) both say how often "
                                "each point is flown")
    if "grid_points" in samp and method != "grid":
        raise CampaignSpecError(f"[sampling] grid_points is for method = \"grid\", not {method!r}: remove it")

    overrides: dict[str, Any] = {}
    for k, v in _table(data, "overrides").items():
        _scenario_key("[overrides]", k)
        overrides[k] = _check_scenario_value(f'[overrides] "{k}"', k, v)
    for k, v in _table(data, "faults").items():
        key = f"faults.{k}"
        if key not in _scenario_fields():
            raise _unknown("[faults]", k, [f.name for f in fields(SECTIONS["faults"])])
        overrides[key] = _check_scenario_value(f"[faults] {k}", key, v)
    for k in overrides:
        if k in env_t:
            raise CampaignSpecError(f'"{k}" is both in [envelope] and fixed ([overrides] or [faults]): keep one')

    rand_t = dict(_table(data, "randomization"))
    preset = _str("[randomization] preset", rand_t.pop("preset", "none"), ("none", "mild"))
    rfields = [f.name for f in fields(Randomization)]
    for k in rand_t:
        if k not in rfields:
            raise _unknown("[randomization]", k, ["preset", *rfields])
    try:
        rbase = Randomization.mild() if preset == "mild" else Randomization()
        randomization = dataclasses.replace(rbase, **{k: tuple(v) if isinstance(v, list) else v for k, v in rand_t.items()})
    except (TypeError, ValueError) as exc:
        raise CampaignSpecError(f"[randomization]: {exc}") from None

    run = _table(data, "run")
    _check_keys("[run]", run, "run")
    loop = _str("[run] loop", run.get("loop", "truth"), tuple(LOOPS))
    sensing = _str("[run] sensing", run.get("sensing", "ideal"), SENSING_PROFILES)
    controller = _str("[run] controller", run.get("controller", "baseline"))
    if Path(controller).suffix in (".py", ".zip"):
        path = _resolve(base, controller)
        if not path.is_file():
            raise CampaignSpecError(f"[run] controller = {controller!r}: no such file ({path})")
        controller = str(path.resolve())
    else:
        from landsim.paths import policies_dir

        if not (policies_dir() / f"{controller}.py").is_file():
            raise CampaignSpecError(f"[run] controller = {controller!r}: no controller of that name in policies/; "
                                    "give a name such as 'baseline' or the path of a .py or .zip")

    b = _table(data, "bounds")
    _check_keys("[bounds]", b, "bounds")
    try:
        bounds = SuccessBounds(**{k: _number(f"[bounds] {k}", v) for k, v in b.items()})
    except ValueError as exc:
        raise CampaignSpecError(f"[bounds]: {exc}") from None

    rep = _table(data, "report")
    _check_keys("[report]", rep, "report")
    group_by = rep.get("group_by", [])
    if not isinstance(group_by, list) or not all(isinstance(g, str) for g in group_by):
        raise CampaignSpecError(f"[report] group_by = {group_by!r} must be a list of strings")
    for g in group_by:
        if g != "scenario" and g not in env_t:
            raise CampaignSpecError(f"[report] group_by: '{g}' is neither \"scenario\" nor an [envelope] key "
                                    f"({_close(g, ['scenario', *env_t])}envelope keys: {', '.join(env_t) or 'none'})")
    bins = _int("[report] bins", rep.get("bins", 4), 1, 50)
    worst = _int("[report] worst", rep.get("worst", 10), 0, 1000)

    return CampaignSpec(
        name=nm, description=desc, seed=seed, episodes_per_point=n, scenarios=tuple(names), base_data=base_data,
        envelope=envelope, method=method, grid_points=points, overrides=overrides, randomization=randomization,
        loop=loop, controller=controller, sensing=sensing, bounds=bounds, group_by=tuple(group_by), bins=bins,
        worst=worst, source=source, text=text, seeds=seeds, cases=cases,
    )


def builtin_campaigns() -> dict[str, Path]:
    """Names and files of the example specs in ``campaigns/``."""
    try:
        return {p.stem: p for p in sorted(campaigns_dir().glob("*.toml"))}
    except FileNotFoundError:
        return {}


def load_spec(name_or_path: str | Path) -> CampaignSpec:
    """Load an example spec by name (``"quick"``) or a spec file by path.

    Raises:
        CampaignSpecError: unknown name, missing or unreadable file, invalid
            TOML, or any invalid key or value (the message names it and the fix).
    """
    text = str(name_or_path)
    builtins = builtin_campaigns()
    path = builtins.get(text, Path(text))
    if not path.is_file():
        raise CampaignSpecError(
            f"no campaign spec at '{text}'" + (" (not a file)" if path.exists() else "")
            + f": give the path of a .toml file or one of the examples: {', '.join(builtins) or 'none installed'}")
    try:
        body = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise CampaignSpecError(f"cannot read campaign spec '{path}': {exc}") from None
    return spec_from_text(body, name=path.stem, source=str(path), where=str(path))


def spec_from_text(text: str, *, name: str, source: str = "", where: str = "") -> CampaignSpec:
    """Parse and validate a spec's TOML text (paths in it relative to ``source``'s
    folder); ``where`` prefixes the error messages (default: ``source``)."""
    where = where or source or name
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise CampaignSpecError(f"campaign spec '{where}' is not valid TOML: {exc}") from None
    try:
        return spec_from_dict(data, name=name, source=source, text=text)
    except CampaignSpecError as exc:
        raise CampaignSpecError(f"{where}: {exc}") from None


def schema_text() -> str:
    """The spec schema as a Markdown table (README)."""
    lines = ["| key | type | default | meaning |", "| --- | --- | --- | --- |"]
    for table, keys in SCHEMA.items():
        for k, m in keys.items():
            name = k if not table else f"[{table}] {k}"
            extra = f" ({' / '.join(m['choices'])})" if "choices" in m else ""
            default = "" if m["default"] is None else f"`{json.dumps(m['default'])}`"
            lines.append(f"| `{name}` | {m['type']} | {default} | {m['doc']}{extra} |")
    return "\n".join(lines)
