"""A campaign's report: ``report.md`` with its plots, ``summary.json`` and
the worst cases as scenario files.

``report.md`` holds, in order:

* the campaign: name, description, spec hash, loop, controller, bounds; the
  episode counts (total, flown, not flown by outcome); the run's wall time,
  backend and workers when the run is given;
* per group a table: episodes flown, successes and the success rate with its
  Wilson 95 % interval, for the spec's bounds and for the project's (10 m /
  2 m / 1 m/s); crashes, timeouts, out-of-bounds, errors; sink rate p50 / p95
  and |along| / |across| p95 at touchdown. The groups are ``[report]
  group_by``: the base scenario and/or envelope keys (a range split into
  ``bins`` equal-width bins over [low, high], a set by value; several keys:
  their combinations); without ``group_by``, one group ``all``;
* the outcome counts per group;
* on the estimate loops, the estimation errors per group (p50 / p95 / max of
  the fused and vision attitude RMS errors and of the attitude NEES);
* the worst cases (lowest margin among the flown episodes, errors included):
  their figures, a scenario file ``worst/case-<index>.toml`` each (the
  episode's scenario, with the command that flies it again as a comment) and
  that command;
* the episodes not flown (``unflyable``, ``trim-failed``): counts by outcome
  and by reason, and the first few;
* the plots: ``dispersion.png`` (touchdowns on the runway, the bounds box and
  the 95 % covariance ellipse), ``sink.png`` (sink-rate histogram with its
  percentiles and the bound) and ``success.png`` (success rate per group with
  Wilson error bars; only with more than one group).

``summary.json`` holds the same figures as plain data (non-finite numbers as
``null``); :func:`format_summary` gives a few lines of it for the terminal.

Rates count the flown episodes only (an ``error`` is flown and failed).
Percentiles are numpy's (linear interpolation) over the finite values only;
``null`` / "-" where there is none. Every file is written to a temporary name
and renamed (:mod:`landsim.fileio`).
"""

from __future__ import annotations

import itertools
import math
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np

from landsim.campaign.episode import NOT_FLOWN, param_column, reproduce_command
from landsim.campaign.spec import CampaignSpec
from landsim.fileio import atomic_path, write_atomic
from landsim.judge import PROJECT_BOUNDS
from landsim.stats import chi2_quantile, wilson_interval

__all__ = ["format_summary", "write_report"]

#: Outcomes in the order the tables give them.
OUTCOMES = ("landed", "go-around", "crashed", "timeout", "out-of-bounds", "interrupted", "error", *NOT_FLOWN)
#: Estimation figures of the estimate loops: column -> short name.
ESTIMATION = {
    **{f"est_fused_{a}_rms_deg": f"fused {a} RMS [deg]" for a in ("roll", "pitch", "yaw")},
    **{f"est_vision_{a}_rms_deg": f"vision {a} RMS [deg]" for a in ("roll", "pitch", "yaw")},
    "est_nees_attitude": "NEES attitude",
}
_NUMBERS = ("margin", "td_along_m", "td_across_m", "td_sink_rate_mps", "run_wall_s", *ESTIMATION)
_PLOTS = ("dispersion.png", "sink.png", "success.png")
_NOT_FLOWN_SHOWN = 5  #: reasons and examples listed for the episodes not flown
_GROUP_LINES = 6  #: groups in format_summary
_DPI = 110


# ------------------------------------------------------------------ the figures
def _columns(table) -> dict[str, np.ndarray]:
    """The columns the report reads, as numpy arrays (strings as objects)."""
    cols = {"index": np.asarray(table.column("index").to_pylist(), dtype=np.int64)}
    for name in ("scenario", "outcome", "reason", "spec_hash"):
        cols[name] = np.asarray(table.column(name).to_pylist(), dtype=object)
    for name in ("flown", "success", "success_project"):
        cols[name] = np.asarray(table.column(name).to_pylist(), dtype=bool)
    for name in _NUMBERS:
        values = table.column(name).to_pylist() if name in table.column_names else [None] * table.num_rows
        cols[name] = np.asarray([math.nan if v is None else v for v in values], dtype=float)
    cols["seed"] = np.asarray(table.column("seed").to_pylist(), dtype=object)  # 63-bit ints stay exact
    for name in table.column_names:
        if name.startswith("p."):
            cols[name] = np.asarray(table.column(name).to_pylist(), dtype=object)
    return cols


def _percentiles(values: np.ndarray, qs=(50, 95), *, with_max: bool = False) -> dict[str, float | None]:
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    out: dict[str, float | None] = {f"p{q:g}": None for q in qs}
    if v.size:
        out.update({f"p{q:g}": float(x) for q, x in zip(qs, np.percentile(v, qs))})
    if with_max:
        out["max"] = float(v.max()) if v.size else None
    return out


def _rate(successes: int, n: int) -> dict[str, Any]:
    lo, hi = wilson_interval(int(successes), int(n))
    return {"count": int(successes), "n": int(n), "rate": successes / n if n else None, "ci95": [lo, hi]}


def _group_stats(c: dict[str, np.ndarray], sel: np.ndarray, estimate: bool) -> dict[str, Any]:
    """The figures of the rows ``sel``."""
    flown = sel & c["flown"]
    n = int(flown.sum())
    counts = Counter(c["outcome"][sel].tolist())
    success = _rate(int((flown & c["success"]).sum()), n)
    out = {
        "episodes": int(sel.sum()),
        "flown": n,
        # the spec-bounds figures flat too, for scripts (--fail-under)
        "successes": success["count"], "success_rate": success["rate"], "success_interval": success["ci95"],
        "success": success,
        "success_project": _rate(int((flown & c["success_project"]).sum()), n),
        "outcomes": {o: counts[o] for o in [*OUTCOMES, *sorted(set(counts) - set(OUTCOMES))] if counts[o]},
        "touchdowns": int(np.isfinite(c["td_sink_rate_mps"][flown]).sum()),
        "sink_rate_mps": _percentiles(c["td_sink_rate_mps"][flown]),
        "abs_along_m": _percentiles(np.abs(c["td_along_m"][flown]), (95,)),
        "abs_across_m": _percentiles(np.abs(c["td_across_m"][flown]), (95,)),
    }
    if estimate:
        out["estimation"] = {
            "with_estimates": int(np.isfinite(c["est_fused_roll_rms_deg"][flown]).sum()),
            **{k: _percentiles(c[k][flown], with_max=True) for k in ESTIMATION},
        }
    return out


# ------------------------------------------------------------------ the groups
def _classes(spec: CampaignSpec, c: dict[str, np.ndarray], key: str) -> tuple[list[str], np.ndarray]:
    """The class labels of one ``group_by`` key and each row's class number."""
    if key == "scenario":
        names = list(spec.scenarios) + sorted(set(c["scenario"].tolist()) - set(spec.scenarios))
        lookup = {s: i for i, s in enumerate(names)}
        return names, np.asarray([lookup[s] for s in c["scenario"]], dtype=int)
    dim = next(r for r in spec.envelope if r.key == key)
    values = c.get(param_column(key), np.full(len(c["index"]), None, dtype=object)).tolist()
    if dim.is_set:
        names = list(dim.values)
        names += [v for v in dict.fromkeys(values) if v not in names]  # not in the spec (None: no column)
        lookup = {v: i for i, v in enumerate(names)}
        return [f"{key} = {v}" for v in names], np.asarray([lookup[v] for v in values], dtype=int)
    v = np.asarray([math.nan if x is None else x for x in values], dtype=float)
    bad = ~np.isfinite(v)
    width = dim.high - dim.low
    if width > 0:
        edges = np.linspace(dim.low, dim.high, spec.bins + 1)
        labels = [f"{key} in [{a:g}, {b:g}{']' if i == spec.bins - 1 else ')'}"
                  for i, (a, b) in enumerate(itertools.pairwise(edges))]
        code = np.clip(np.floor((np.where(bad, dim.low, v) - dim.low) / width * spec.bins), 0, spec.bins - 1)
    else:
        labels, code = [f"{key} = {dim.low:g}"], np.zeros(len(v))
    code = code.astype(int)
    if bad.any():
        code[bad] = len(labels)
        labels.append(f"{key} = n/a")
    return labels, code


def _groups(spec: CampaignSpec, c: dict[str, np.ndarray]) -> list[tuple[str, dict[str, str], np.ndarray]]:
    """(label, key -> class label, row mask) of each group with rows, in order."""
    n = len(c["index"])
    if not spec.group_by:
        return [("all", {}, np.ones(n, dtype=bool))]
    parts = [_classes(spec, c, key) for key in spec.group_by]
    out = []
    for combo in itertools.product(*(range(len(labels)) for labels, _ in parts)):
        sel = np.ones(n, dtype=bool)
        for (_, code), i in zip(parts, combo):
            sel &= code == i
        if sel.any():
            keys = {key: parts[j][0][i] for j, (key, i) in enumerate(zip(spec.group_by, combo))}
            out.append((", ".join(keys.values()), keys, sel))
    return out


# ------------------------------------------------------------------ worst cases, not flown
def _worst(spec: CampaignSpec, out: Path, table, c: dict[str, np.ndarray]) -> list[dict[str, Any]]:
    """The ``spec.worst`` flown rows of lowest margin, each written as a case file."""
    rows = np.flatnonzero(c["flown"])
    margin = np.nan_to_num(c["margin"][rows], nan=-math.inf)
    rows = rows[np.lexsort((c["index"][rows], margin))][: spec.worst]
    folder = out / "worst"
    if len(rows):
        folder.mkdir(parents=True, exist_ok=True)
    cases = []
    for r in rows.tolist():
        index = int(c["index"][r])
        name = f"case-{index}.toml"
        command = reproduce_command(spec, str(folder / name), int(c["seed"][r]))
        text = table.column("scenario_toml")[r].as_py() or ""
        if text:
            write_atomic(folder / name, _case_text(text, command).encode())
        cases.append({
            "index": index, "scenario": c["scenario"][r], "seed": int(c["seed"][r]),
            "params": {k[2:]: c[k][r] for k in c if k.startswith("p.")},
            "outcome": c["outcome"][r], "reason": c["reason"][r],
            "touchdown": {k: float(c[f"td_{k}"][r]) for k in ("along_m", "across_m", "sink_rate_mps")},
            "margin": float(c["margin"][r]),
            "file": f"worst/{name}" if text else None, "command": command,
        })
    keep = {case["file"] for case in cases}
    for old in folder.glob("case-*.toml") if folder.is_dir() else ():
        if f"worst/{old.name}" not in keep:  # a case of an earlier report of this folder
            old.unlink()
    return cases


def _case_text(toml_text: str, command: str) -> str:
    """The row's scenario file with the command as a second comment line."""
    line = f"# reproduce: {command}\n"
    head, _, rest = toml_text.partition("\n")
    return f"{head}\n{line}{rest}" if head.startswith("#") else line + toml_text


def _not_flown(c: dict[str, np.ndarray]) -> dict[str, Any]:
    rows = np.flatnonzero(~c["flown"])
    reasons = Counter(c["reason"][rows].tolist())
    return {
        "count": len(rows),
        "by_outcome": dict(Counter(c["outcome"][rows].tolist())),
        "by_reason": [{"reason": r, "count": k} for r, k in reasons.most_common(_NOT_FLOWN_SHOWN)],
        "reasons": len(reasons),
        "first": [{"index": int(c["index"][r]), "scenario": c["scenario"][r], "outcome": c["outcome"][r],
                   "reason": c["reason"][r]} for r in rows[:_NOT_FLOWN_SHOWN].tolist()],
    }


# ------------------------------------------------------------------ summary
def _summary(spec: CampaignSpec, c, groups, run) -> dict[str, Any]:
    estimate = spec.navigation == "estimate"
    everything = np.ones(len(c["index"]), dtype=bool)
    overall = _group_stats(c, everything, estimate)
    overall["sink_rate_mps"] = _percentiles(c["td_sink_rate_mps"][c["flown"]], (50, 95, 99))
    warnings = []
    if len(c["index"]) < spec.episode_count():
        warnings.append(f"{len(c['index'])} of the spec's {spec.episode_count()} episodes have a row "
                        "(an interrupted campaign: --resume flies the rest)")
    elif len(c["index"]) > spec.episode_count():
        warnings.append(f"{len(c['index'])} rows for the spec's {spec.episode_count()} episodes")
    other = sorted(set(c["spec_hash"].tolist()) - {spec.content_hash})
    if other:
        warnings.append(f"rows of other specs in the table: {', '.join(map(str, other))}")
    return {
        "campaign": {
            "name": spec.name, "description": spec.description, "spec_hash": spec.content_hash, "loop": spec.loop,
            "navigation": spec.navigation, "controller": spec.controller, "sensing": spec.sensing,
            "bounds": {"along_m": spec.bounds.along_m, "across_m": spec.bounds.across_m,
                       "sink_rate_mps": spec.bounds.sink_rate_mps},
            "project_bounds": {"along_m": PROJECT_BOUNDS.along_m, "across_m": PROJECT_BOUNDS.across_m,
                               "sink_rate_mps": PROJECT_BOUNDS.sink_rate_mps},
            "group_by": list(spec.group_by), "bins": spec.bins,
        },
        "run": None if run is None else {
            "wall_s": run.wall_s, "backend": run.backend, "workers": run.workers,
            "flown_now": run.flown_now, "skipped": run.skipped},
        "episodes": {
            "total": len(c["index"]), "in_spec": spec.episode_count(), "flown": int(c["flown"].sum()),
            "not_flown": int((~c["flown"]).sum()),
            "not_flown_by_outcome": dict(Counter(c["outcome"][~c["flown"]].tolist())),
            "episode_time_s": float(np.nansum(c["run_wall_s"])),
        },
        "overall": overall,
        "groups": [{"label": label, "keys": keys, **_group_stats(c, sel, estimate)} for label, keys, sel in groups],
        "outcomes": overall["outcomes"],
        "worst": [],
        "not_flown": _not_flown(c),
        "plots": [],
        "warnings": warnings,
    }


def _plain(obj: Any) -> Any:
    """``obj`` as JSON data: numpy scalars as Python ones, non-finite floats as None."""
    if isinstance(obj, dict):
        return {str(k): _plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_plain(v) for v in obj]
    if isinstance(obj, np.generic):
        obj = obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


# ------------------------------------------------------------------ plots
def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path: Path) -> None:
    plt = _pyplot()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=_DPI)
    plt.close(fig)


def _marker_style(n: int) -> dict[str, Any]:
    """Small, translucent markers for many points."""
    return {"s": 14 if n < 300 else 6 if n < 3000 else 2, "alpha": 0.85 if n < 300 else 0.5 if n < 3000 else 0.3}


def _ellipse(x: np.ndarray, y: np.ndarray) -> np.ndarray | None:
    """Points on the 95 % covariance ellipse of (x, y) (chi-square, 2 dof), or None."""
    if len(x) < 3:
        return None
    cov = np.cov(np.vstack([x, y]))
    if not np.all(np.isfinite(cov)):
        return None
    w, v = np.linalg.eigh(cov)
    if w.min() <= 0.0:
        return None
    t = np.linspace(0.0, 2.0 * math.pi, 200)
    unit = np.vstack([np.cos(t), np.sin(t)])
    return (v @ (np.sqrt(chi2_quantile(0.95, 2) * w)[:, None] * unit)).T + [x.mean(), y.mean()]


def _plot_dispersion(spec: CampaignSpec, c, groups, path: Path) -> bool:
    """Touchdowns on the runway: the whole spread (left) and the runway itself
    (right, with the bounds and the 95 % ellipse of the landings). Points are
    coloured by group when there are a few groups, else by how the flight
    ended (a legend of many groups hides the picture)."""
    x, y = c["td_along_m"], c["td_across_m"]
    ok = c["flown"] & np.isfinite(x) & np.isfinite(y)
    if not ok.any():
        return False
    plt = _pyplot()
    from matplotlib.patches import Rectangle

    b = spec.bounds
    rw = spec.base_data[spec.scenarios[0]]["runway"]
    x0, length, half = -float(rw["threshold_to_aim_m"]), float(rw["length_m"]), float(rw["width_m"]) / 2
    style = _marker_style(int(ok.sum()))
    varied = any(r.key in ("runway.length_m", "runway.width_m", "runway.threshold_to_aim_m") for r in spec.envelope)
    runway_label = f"runway of {spec.scenarios[0]}" + (" (the envelope varies it)" if varied else "")
    if len(groups) <= 4:
        sets = [(f"{label} ({'within' if good else 'out of'} bounds)", ok & sel & (c["success"] == good),
                 "o" if good else "x", f"C{g}") for g, (label, _, sel) in enumerate(groups) for good in (True, False)]
    else:
        landed = c["outcome"] == "landed"
        sets = [("landed within bounds", ok & c["success"], "o", "C2"),
                ("landed out of bounds", ok & landed & ~c["success"], "o", "C1"),
                ("crashed", ok & (c["outcome"] == "crashed"), "x", "C3"),
                ("touched down, then out of the runway or box", ok & ~landed & (c["outcome"] != "crashed"), "x", "C4")]
    landed_td = ok & (c["outcome"] == "landed")
    ell = _ellipse(x[landed_td], y[landed_td])
    fig, axes = plt.subplots(1, 2, figsize=(13, 5.2), constrained_layout=True, gridspec_kw={"width_ratios": [1, 1.35]})
    zoom = (x0 - 15.0, x0 + length + 15.0, -max(2.0 * half, 3.0 * b.across_m), max(2.0 * half, 3.0 * b.across_m))
    for ax, zoomed in zip(axes, (False, True)):
        ax.add_patch(Rectangle((x0, -half), length, 2 * half, fc="0.93", ec="0.45", lw=1.0,
                               label=runway_label, zorder=0))
        ax.axhline(0.0, color="0.6", ls="--", lw=0.8, zorder=1)
        ax.add_patch(Rectangle((-b.along_m, -b.across_m), 2 * b.along_m, 2 * b.across_m, fill=False, ec="green",
                               lw=1.4, label=f"bounds ±{b.along_m:g} m, ±{b.across_m:g} m", zorder=3))
        for label, m, marker, colour in sets:
            if m.any():
                ax.scatter(x[m], y[m], marker=marker, color=colour, lw=0 if marker == "o" else 0.8, zorder=2,
                           label=f"{label}: {int(m.sum())}", **style)
        if ell is not None:
            ax.plot(ell[:, 0], ell[:, 1], color="k", lw=1.2, zorder=4,
                    label=f"95 % covariance ellipse of the {int(landed_td.sum())} landings")
        ax.grid(alpha=0.3)
        ax.set(xlabel="along the runway from the aim point [m]", ylabel="right of the centre line [m]")
        if zoomed:
            ax.set_xlim(zoom[0], zoom[1])
            ax.set_ylim(zoom[2], zoom[3])
            outside = ok & ~((x >= zoom[0]) & (x <= zoom[1]) & (y >= zoom[2]) & (y <= zoom[3]))
            ax.set_title(f"the runway ({int(outside.sum())} touchdowns outside this view)", fontsize=10)
            legend = ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0),
                               markerscale=3 if style["s"] < 10 else 1)
            for handle in legend.legend_handles:
                handle.set_alpha(1.0)
        else:
            ax.set_title(f"{spec.name}: all {int(ok.sum())} touchdowns", fontsize=10)
    _save(fig, path)
    return True


def _plot_sink(spec: CampaignSpec, c, summary, path: Path) -> bool:
    v = c["td_sink_rate_mps"][c["flown"]]
    v = v[np.isfinite(v)]
    if not v.size:
        return False
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(8, 4.5), constrained_layout=True)
    ax.hist(v, bins=int(np.clip(np.sqrt(v.size), 10, 60)), color="C0", alpha=0.75)
    p = summary["overall"]["sink_rate_mps"]
    for (name, value), colour in zip(p.items(), ("C1", "C2", "C4")):
        ax.axvline(value, color=colour, ls="--", lw=1.2, label=f"{name} {value:.3f} m/s")
    ax.axvline(spec.bounds.sink_rate_mps, color="red", lw=1.6, label=f"bound {spec.bounds.sink_rate_mps:g} m/s")
    ax.set(xlabel="sink rate at touchdown [m/s]", ylabel="episodes", title=f"{spec.name}: {v.size} touchdowns")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    _save(fig, path)
    return True


def _plot_success(spec: CampaignSpec, summary, path: Path) -> bool:
    groups = [g for g in summary["groups"] if g["flown"]]
    if len(summary["groups"]) < 2 or not groups:
        return False
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(10, max(2.6, 1.4 + 0.32 * len(groups))), constrained_layout=True)
    pos = np.arange(len(groups))
    for key, offset, style, label in (("success", -0.15, {"fmt": "o", "color": "C0"}, "spec bounds"),
                                      ("success_project", 0.15, {"fmt": "s", "color": "0.5", "mfc": "none"},
                                       "project bounds")):
        rate = np.array([g[key]["rate"] for g in groups]) * 100
        ci = np.array([g[key]["ci95"] for g in groups]) * 100
        ax.errorbar(rate, pos + offset, xerr=[rate - ci[:, 0], ci[:, 1] - rate], capsize=3, ms=5, lw=1.2,
                    label=f"{label} (Wilson 95 %)", **style)
    ax.set_yticks(pos, [f"{g['label']} (n {g['flown']})" for g in groups], fontsize=8)
    ax.invert_yaxis()
    ax.set(xlim=(-2, 102), xlabel="success rate [%]", title=f"{spec.name}: success per group")
    ax.grid(alpha=0.3, axis="x")
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    _save(fig, path)
    return True


# ------------------------------------------------------------------ report.md
def _num(v: Any, fmt: str = ".3f") -> str:
    return "-" if v is None or (isinstance(v, float) and not math.isfinite(v)) else format(v, fmt)


def _margin_text(margin: float | None) -> str:
    return "-inf (no touchdown figures)" if margin is None else f"{margin:.3f}"  # None: -inf in summary.json


def _rate_text(r: dict[str, Any]) -> str:
    if not r["n"]:
        return "-"
    lo, hi = r["ci95"]
    return f"{100 * r['rate']:.1f} % ({100 * lo:.1f}-{100 * hi:.1f})"


def _short(text: str, n: int = 120) -> str:
    return text if len(text) <= n else text[: n - 3] + "..."


def _cell(text: Any) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ")


def _table(header: list[str], rows: list[list[Any]]) -> list[str]:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    return lines + ["| " + " | ".join(_cell(x) for x in row) + " |" for row in rows] + [""]


def _with_overall(summary) -> list[dict[str, Any]]:
    groups = summary["groups"]
    return groups + [{"label": "**all**", **summary["overall"]}] if len(groups) > 1 else groups


def _md_header(s) -> list[str]:
    camp, ep, run = s["campaign"], s["episodes"], s["run"]
    b = camp["bounds"]
    not_flown = ", ".join(f"{o} {k}" for o, k in ep["not_flown_by_outcome"].items()) or "none"
    lines = [f"# Campaign report: {camp['name']}", ""]
    if camp["description"]:
        lines += [camp["description"], ""]
    lines += [
        (f"- spec hash `{camp['spec_hash']}`; loop `{camp['loop']}` (navigation {camp['navigation']}); "
        f"controller `{camp['controller']}`; sensing `{camp['sensing']}`"),
        (f"- bounds: |along| <= {b['along_m']:g} m, |across| <= {b['across_m']:g} m, sink <= {b['sink_rate_mps']:g} m/s "
        "(project bounds: 10 m / 2 m / 1 m/s)"),
        f"- episodes: {ep['total']} (spec: {ep['in_spec']}), flown {ep['flown']}, not flown {ep['not_flown']} ({not_flown})",
    ]
    if run is not None:
        lines.append(f"- this run: {run['wall_s']:.1f} s wall time on `{run['backend']}` with {run['workers']} "
                     f"worker(s); {run['flown_now']} episodes flown now, {run['skipped']} already on disk")
    lines.append(f"- episode time, all rows: {ep['episode_time_s']:.1f} s")
    lines += [f"- **warning:** {w}" for w in s["warnings"]]
    o = s["overall"]
    return lines + ["", (f"**Success (spec bounds): {o['success']['count']}/{o['flown']} = {_rate_text(o['success'])}**; "
                    f"project bounds: {o['success_project']['count']}/{o['flown']} = {_rate_text(o['success_project'])}. "
                    "Rates over the flown episodes, with Wilson 95 % intervals."), ""]


def _md_groups(s) -> list[str]:
    header = ["group", "flown", "success", "rate (95 % CI)", "success (project)", "rate (95 % CI)", "go-around",
              "crashed", "timeout", "out-of-bounds", "error", "sink p50 [m/s]", "sink p95 [m/s]", "\\|along\\| p95 [m]",
              "\\|across\\| p95 [m]"]
    rows = [[g["label"], g["flown"], g["success"]["count"], _rate_text(g["success"]), g["success_project"]["count"],
             _rate_text(g["success_project"]), *(g["outcomes"].get(o, 0) for o in ("go-around", "crashed", "timeout", "out-of-bounds", "error")),
             _num(g["sink_rate_mps"]["p50"]), _num(g["sink_rate_mps"]["p95"]), _num(g["abs_along_m"]["p95"], ".2f"),
             _num(g["abs_across_m"]["p95"], ".2f")] for g in _with_overall(s)]
    by = ", ".join(s["campaign"]["group_by"]) or "none"
    return [f"## Groups (by {by})", ""] + _table(header, rows)


def _md_outcomes(s) -> list[str]:
    present = [o for o in [*OUTCOMES, *s["overall"]["outcomes"]] if o in s["overall"]["outcomes"]]
    present = list(dict.fromkeys(present)) or ["landed"]
    rows = [[g["label"], g["episodes"], *(g["outcomes"].get(o, 0) for o in present)] for g in _with_overall(s)]
    return ["## Outcomes", ""] + _table(["group", "episodes", *present], rows)


def _md_estimation(s) -> list[str]:
    if s["campaign"]["navigation"] != "estimate":
        return []
    header = ["group", "with estimates", *ESTIMATION.values()]
    rows = [[g["label"], g["estimation"]["with_estimates"],
             *(" / ".join(_num(g["estimation"][k][q], ".3g") for q in ("p50", "p95", "max")) for k in ESTIMATION)]
            for g in _with_overall(s)]
    return ["## Estimation errors", "", ("Each cell: p50 / p95 / max over the flown episodes with an accepted vision "
            "fix (attitude errors of the fused estimate and of vision alone, per episode RMS; mean attitude NEES, "
            "3 dof)."), ""] + _table(header, rows)


def _md_worst(s) -> list[str]:
    if not s["worst"]:
        return ["## Worst cases", "", "No flown episode.", ""]
    rows = []
    for w in s["worst"]:
        params = ", ".join(f"{k} = {_num(v, '.4g') if isinstance(v, float) else v}" for k, v in w["params"].items())
        td = w["touchdown"]
        rows.append([w["index"], w["scenario"], params or "-", w["outcome"], _short(w["reason"], 80),
                     _num(td["along_m"], "+.2f"),
                     _num(td["across_m"], "+.2f"), _num(td["sink_rate_mps"]), _margin_text(w["margin"]),
                     f"[{Path(w['file']).name}]({w['file']})" if w["file"] else "-"])
    lines = ["## Worst cases", "", (f"The {len(rows)} flown episodes of lowest margin (errors first). Each case file is "
             "the episode's scenario; the command flies it again exactly:"), ""]
    lines += _table(["index", "scenario", "params", "outcome", "reason", "along [m]", "across [m]", "sink [m/s]", "margin",
                     "case"], rows)
    commands = [f"# episode {w['index']}: {w['outcome']}, margin {_margin_text(w['margin'])}\n{w['command']}"
                for w in s["worst"]]
    return lines + ["```sh", *commands, "```", ""]


def _md_not_flown(s) -> list[str]:
    nf = s["not_flown"]
    if not nf["count"]:
        return []
    lines = ["## Not flown", "", f"{nf['count']} episodes were not flown ("
             + ", ".join(f"{o} {k}" for o, k in nf["by_outcome"].items())
             + f"); they count in no rate. {nf['reasons']} distinct reasons, the most frequent:", ""]
    lines += _table(["count", "reason"], [[r["count"], _short(r["reason"], 200)] for r in nf["by_reason"]])
    lines += [f"The first {len(nf['first'])}:", ""]
    return lines + _table(["index", "scenario", "outcome", "reason"],
                          [[f["index"], f["scenario"], f["outcome"], _short(f["reason"], 200)] for f in nf["first"]])


def _md_plots(s) -> list[str]:
    if not s["plots"]:
        return ["## Plots", "", "No touchdown to plot.", ""]
    return ["## Plots", ""] + [f"![{Path(p).stem}]({p})\n" for p in s["plots"]]


def _markdown(s: dict[str, Any]) -> str:
    parts = (_md_header, _md_groups, _md_outcomes, _md_estimation, _md_worst, _md_not_flown, _md_plots)
    return "\n".join(line for part in parts for line in part(s))


# ------------------------------------------------------------------ public
def write_report(spec: CampaignSpec, out: Path, table, *, run=None) -> dict[str, Any]:
    """Write ``report.md``, its plots, ``summary.json`` and ``worst/case-*.toml``
    into ``out`` for the rows ``table`` of ``spec``; returns the summary (as
    written to ``summary.json``). ``run`` (a :class:`~landsim.campaign.run.CampaignRun`)
    adds the wall time, backend and workers."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    c = _columns(table)
    groups = _groups(spec, c)
    summary = _summary(spec, c, groups, run)
    summary["worst"] = _worst(spec, out, table, c)
    made = {
        "dispersion.png": _plot_dispersion(spec, c, groups, out / "dispersion.png"),
        "sink.png": _plot_sink(spec, c, summary, out / "sink.png"),
        "success.png": _plot_success(spec, summary, out / "success.png"),
    }
    for name in _PLOTS:
        if not made[name] and (out / name).is_file():
            (out / name).unlink()  # from an earlier report of this folder
    summary["plots"] = [name for name in _PLOTS if made[name]]
    summary = _plain(summary)
    write_atomic(out / "report.md", _markdown(summary).encode())
    from landsim.io.report import write_json

    write_json(out / "summary.json", summary)
    return summary


def format_summary(summary: dict[str, Any]) -> str:
    """About ten lines of the summary for the terminal."""
    camp, ep, o = summary["campaign"], summary["episodes"], summary["overall"]
    run = summary.get("run")
    took = (f", {run['wall_s']:.1f} s ({run['backend']}, {run['workers']} worker{'' if run['workers'] == 1 else 's'})"
            if run else "")
    lines = [(f"campaign {camp['name']!r} (spec {camp['spec_hash']}, {camp['loop']} loop, {Path(camp['controller']).name}): "
             f"{ep['total']} episode{'' if ep['total'] == 1 else 's'}, {ep['flown']} flown, {ep['not_flown']} not flown{took}")]
    lines.append(f"  success: {o['success']['count']}/{o['flown']} = {_rate_text(o['success'])} (spec bounds, Wilson 95 %); "
                 f"project bounds {o['success_project']['count']}/{o['flown']} = {_rate_text(o['success_project'])}")
    lines.append("  outcomes: " + (", ".join(f"{k} {v}" for k, v in o["outcomes"].items()) or "none"))
    sink = o["sink_rate_mps"]
    lines.append(f"  touchdown: sink p50 {_num(sink['p50'], '.2f')} / p95 {_num(sink['p95'], '.2f')} m/s, "
                 f"|along| p95 {_num(o['abs_along_m']['p95'], '.2f')} m, |across| p95 {_num(o['abs_across_m']['p95'], '.2f')} m")
    groups = summary["groups"] if len(summary["groups"]) > 1 else []
    for g in groups[:_GROUP_LINES]:
        lines.append(f"    {g['label']}: {g['success']['count']}/{g['flown']} = {_rate_text(g['success'])}, "
                     f"crashed {g['outcomes'].get('crashed', 0)}")
    if len(groups) > _GROUP_LINES:
        lines.append(f"    ... {len(groups) - _GROUP_LINES} more groups in report.md")
    if summary["worst"]:
        w = summary["worst"][0]
        lines.append(f"  worst: episode {w['index']} ({w['scenario']}, {w['outcome']}, margin {_margin_text(w['margin'])}): "
                     f"{w['command']}")
    lines += [f"  warning: {w}" for w in summary.get("warnings", [])]
    return "\n".join(lines)
