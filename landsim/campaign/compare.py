"""Two campaigns on the same episodes, compared episode by episode.

Two campaign folders hold the same episodes when they have the same indices
and, per index, the same seed, base scenario and envelope values (``p.*``):
the same spec flown with another controller, loop or sensing. Anything else
is refused (:class:`ValueError` naming the first index and column that
differ), since the paired statistics below mean nothing on other pairs.

Over the episodes flown in both (``A`` and ``B``: the folders, by name):

* success in both / only A / only B / neither, for the campaigns' own bounds
  and for the project's; each rate with its Wilson 95 % interval; the
  difference of the rates (A - B) with its 95 % interval by Newcombe's method
  10 for paired proportions (:func:`newcombe_paired_interval`); the exact
  McNemar p-value (two-sided binomial test on the discordant pairs);
* the sink rate at touchdown over the episodes that touched down in both:
  p50 / p95 of each, the median of the paired differences (A - B) and the
  Wilcoxon signed-rank p-value;
* the crashes (and every outcome) of each, over all episodes.

:func:`compare_campaigns` returns these as plain data and, with ``out``,
writes ``compare.md``, ``compare.json`` and ``compare_sink.png`` there;
:func:`format_comparison` gives the terminal's side-by-side table.
"""

from __future__ import annotations

import contextlib
import math
import os
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np

from landsim.campaign.store import folder_spec, read_meta, read_results
from landsim.fileio import atomic_path, write_atomic
from landsim.judge import PROJECT_BOUNDS
from landsim.stats import wilson_interval

__all__ = ["compare_campaigns", "format_comparison", "newcombe_paired_interval"]


# ------------------------------------------------------------------ statistics
def newcombe_paired_interval(both: int, only_a: int, only_b: int, neither: int,
                             confidence: float = 0.95) -> tuple[float, float]:
    """Interval for ``p_A - p_B`` of paired successes (``both`` = a, ``only_a``
    = b, ``only_b`` = c, ``neither`` = d of the 2x2 table of pairs).

    Newcombe, R. G. (1998). Improved confidence intervals for the difference
    between binomial proportions based on paired data. Statistics in Medicine
    17, 2635-2650: method 10, "square and add" of the two marginal Wilson
    score intervals (l1, u1 for p_A, l2, u2 for p_B), with the correlation of
    the margins, phi, continuity-corrected in its numerator as in the paper
    (also Altman et al., Statistics with Confidence, 2nd ed., 2000, ch. 6;
    Fagerland, Lydersen and Laake, Statistical Analysis of Contingency Tables,
    2017, ch. 8):

        L = D - sqrt((p_A - l1)^2 - 2 phi (p_A - l1)(u2 - p_B) + (u2 - p_B)^2)
        U = D + sqrt((p_B - l2)^2 - 2 phi (p_B - l2)(u1 - p_A) + (u1 - p_A)^2)

    with D = p_A - p_B = (b - c)/n and phi = C / sqrt((a+b)(c+d)(a+c)(b+d)),
    C = ad - bc - n/2 if ad - bc > n/2, 0 if 0 <= ad - bc <= n/2, ad - bc
    if negative; phi = 0 when a margin is empty. ``(-1, 1)`` for n = 0.
    """
    a, b, c, d = (int(v) for v in (both, only_a, only_b, neither))
    n = a + b + c + d
    if n == 0:
        return -1.0, 1.0
    p1, p2 = (a + b) / n, (a + c) / n
    l1, u1 = wilson_interval(a + b, n, confidence)
    l2, u2 = wilson_interval(a + c, n, confidence)
    margins = (a + b) * (c + d) * (a + c) * (b + d)
    cross = a * d - b * c
    numerator = cross - n / 2 if cross > n / 2 else 0.0 if cross >= 0 else cross
    phi = numerator / math.sqrt(margins) if margins > 0 else 0.0
    lower = (p1 - l1) ** 2 - 2 * phi * (p1 - l1) * (u2 - p2) + (u2 - p2) ** 2
    upper = (p2 - l2) ** 2 - 2 * phi * (p2 - l2) * (u1 - p1) + (u1 - p1) ** 2
    return p1 - p2 - math.sqrt(max(lower, 0.0)), p1 - p2 + math.sqrt(max(upper, 0.0))


def _rate(successes: int, n: int) -> dict[str, Any]:
    lo, hi = wilson_interval(int(successes), int(n))
    return {"count": int(successes), "n": int(n), "rate": successes / n if n else None, "ci95": [lo, hi]}


def _paired(sa: np.ndarray, sb: np.ndarray) -> dict[str, Any]:
    """The paired success figures of two boolean arrays (one element per episode)."""
    both, only_a = int(np.sum(sa & sb)), int(np.sum(sa & ~sb))
    only_b, neither = int(np.sum(~sa & sb)), int(np.sum(~sa & ~sb))
    n = both + only_a + only_b + neither
    discordant = only_a + only_b
    if discordant:
        from scipy.stats import binomtest

        p = float(binomtest(only_a, discordant, 0.5, alternative="two-sided").pvalue)
    else:
        p = 1.0
    return {
        "n": n, "both": both, "only_a": only_a, "only_b": only_b, "neither": neither,
        "a": _rate(both + only_a, n), "b": _rate(both + only_b, n),
        "difference": (only_a - only_b) / n if n else None,
        "difference_ci95": list(newcombe_paired_interval(both, only_a, only_b, neither)),
        "mcnemar_p": p,
    }


def _percentiles(v: np.ndarray) -> dict[str, float | None]:
    if not v.size:
        return {"p50": None, "p95": None}
    p50, p95 = np.percentile(v, (50, 95))
    return {"p50": float(p50), "p95": float(p95)}


def _sink(a: np.ndarray, b: np.ndarray) -> dict[str, Any]:
    """Sink-rate figures over the pairs (both finite)."""
    ok = np.isfinite(a) & np.isfinite(b)
    a, b = a[ok], b[ok]
    diff = a - b
    if not diff.size:
        p = None
    elif not np.any(diff):
        p = 1.0  # every pair the same: no evidence of a difference (scipy refuses all-zero differences)
    else:
        from scipy.stats import wilcoxon

        p = float(wilcoxon(diff).pvalue)
    return {"pairs": int(diff.size), "a": _percentiles(a), "b": _percentiles(b),
            "median_difference": float(np.median(diff)) if diff.size else None, "wilcoxon_p": p}


# ------------------------------------------------------------------ the two folders
def _labels(dir_a: Path, dir_b: Path) -> tuple[str, str]:
    """The folder names; longer (parent/name) or marked when the names are the same."""
    ra, rb = dir_a.resolve(), dir_b.resolve()
    if ra.name != rb.name:
        return ra.name, rb.name
    la, lb = f"{ra.parent.name}/{ra.name}", f"{rb.parent.name}/{rb.name}"
    return (la, lb) if la != lb else (f"{ra.name} (A)", f"{rb.name} (B)")


def _campaign_info(folder: Path, label: str, table) -> dict[str, Any]:
    """Name and bounds of the folder's campaign (the project's bounds if its spec no longer loads)."""
    from landsim.campaign.spec import CampaignSpecError

    meta, bounds = {}, PROJECT_BOUNDS
    with contextlib.suppress(OSError, ValueError):
        meta = read_meta(folder)
    with contextlib.suppress(OSError, CampaignSpecError):
        bounds = folder_spec(folder).bounds
    return {
        "label": label, "folder": str(folder), "name": meta.get("name", folder.name),
        "spec_hash": sorted(set(table.column("spec_hash").to_pylist())),
        "bounds": {k: float(getattr(bounds, k)) for k in ("along_m", "across_m", "sink_rate_mps")},
    }


def _same(x: Any, y: Any) -> bool:
    return x == y or (isinstance(x, float) and isinstance(y, float) and math.isnan(x) and math.isnan(y))


def _check_same_episodes(ta, tb, la: str, lb: str) -> None:
    """Raise ValueError naming the first index and column where the two differ."""
    ia, ib = ta.column("index").to_pylist(), tb.column("index").to_pylist()
    if set(ia) != set(ib):
        first = min(set(ia) ^ set(ib))
        have, lack = (la, lb) if first in set(ia) else (lb, la)
        raise ValueError(f"campaigns {la} and {lb} do not hold the same episodes: index {first} (column 'index') "
                         f"is in {have} but not in {lack} ({len(ia)} and {len(ib)} rows); compare campaigns of the "
                         "same spec, each finished (or resumed until it is)")
    params = sorted({c for c in ta.column_names + tb.column_names if c.startswith("p.")})
    found = None  # (index, what differs)
    for col in ("seed", "scenario", *params) if ia else ():
        if col not in ta.column_names or col not in tb.column_names:
            have, lack = (la, lb) if col in ta.column_names else (lb, la)
            diff = (ia[0], f"column '{col}' is in {have} but not in {lack}")
        else:
            diff = next(((i, f"column '{col}' is {x!r} in {la} and {y!r} in {lb}") for i, x, y in
                         zip(ia, ta.column(col).to_pylist(), tb.column(col).to_pylist()) if not _same(x, y)), None)
        if diff is not None and (found is None or diff[0] < found[0]):
            found = diff
    if found is not None:
        raise ValueError(f"campaigns {la} and {lb} do not hold the same episodes: at index {found[0]}, {found[1]}; "
                         "compare campaigns of the same spec (seed, scenarios, envelope and sampling) flown with "
                         "other controllers or loops")


def _arrays(table) -> dict[str, np.ndarray]:
    def floats(name):
        return np.asarray([math.nan if v is None else v for v in table.column(name).to_pylist()], dtype=float)

    return {
        "flown": np.asarray(table.column("flown").to_pylist(), dtype=bool),
        "success": np.asarray(table.column("success").to_pylist(), dtype=bool),
        "success_project": np.asarray(table.column("success_project").to_pylist(), dtype=bool),
        "outcome": np.asarray(table.column("outcome").to_pylist(), dtype=object),
        "sink": floats("td_sink_rate_mps"),
    }


# ------------------------------------------------------------------ public
def compare_campaigns(dir_a: str | os.PathLike, dir_b: str | os.PathLike, *,
                      out: str | os.PathLike | None = None) -> dict[str, Any]:
    """Compare two campaign folders episode by episode (see the module docstring).

    Returns the figures as plain data (non-finite numbers as None); with
    ``out``, also writes ``compare.md``, ``compare.json`` and
    ``compare_sink.png`` into that folder (created if missing).

    Raises:
        FileNotFoundError: a folder holds no results.
        ValueError: the two do not hold the same episodes (the message names
            the first index and column that differ).
    """
    dir_a, dir_b = Path(dir_a), Path(dir_b)
    ta, tb = read_results(dir_a), read_results(dir_b)
    la, lb = _labels(dir_a, dir_b)
    _check_same_episodes(ta, tb, la, lb)
    a, b = _arrays(ta), _arrays(tb)
    both = a["flown"] & b["flown"]
    info_a, info_b = _campaign_info(dir_a, la, ta), _campaign_info(dir_b, lb, tb)
    warnings = []
    if info_a["bounds"] != info_b["bounds"]:
        warnings.append("the two specs have different bounds: 'success (spec bounds)' compares different "
                        "criteria; 'success (project bounds)' is the like-for-like one")
    result = {
        "a": info_a, "b": info_b,
        "episodes": len(a["flown"]),
        "paired": int(both.sum()),  #: episodes flown in both: the pairs the statistics count
        "flown": {"a": int(a["flown"].sum()), "b": int(b["flown"].sum()), "both": int(both.sum())},
        "success": _paired(a["success"][both], b["success"][both]),
        "success_project": _paired(a["success_project"][both], b["success_project"][both]),
        "sink_rate_mps": _sink(np.where(both, a["sink"], math.nan), np.where(both, b["sink"], math.nan)),
        "crashes": {"a": int(np.sum(a["outcome"] == "crashed")), "b": int(np.sum(b["outcome"] == "crashed"))},
        "outcomes": {"a": dict(Counter(a["outcome"].tolist())), "b": dict(Counter(b["outcome"].tolist()))},
        "warnings": warnings,
    }
    result = _plain(result)
    if out is not None:
        _write(Path(out), result, a["sink"][both], b["sink"][both])
    return result


def _plain(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {k: _plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_plain(v) for v in obj]
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


# ------------------------------------------------------------------ text
def _n(v: Any, fmt: str = ".3f") -> str:
    return "-" if v is None else format(v, fmt)


def _rate_text(r: dict[str, Any]) -> str:
    if not r["n"]:
        return "-"
    return f"{r['count']}/{r['n']} = {100 * r['rate']:.1f} % ({100 * r['ci95'][0]:.1f}-{100 * r['ci95'][1]:.1f})"


def _diff_text(p: dict[str, Any]) -> str:
    if p["difference"] is None:
        return "-"
    lo, hi = p["difference_ci95"]
    return f"{100 * p['difference']:+.1f} pts ({100 * lo:+.1f} to {100 * hi:+.1f}), McNemar p = {p['mcnemar_p']:.3g}"


def _rows(r: dict[str, Any]) -> list[tuple[str, str, str, str]]:
    """(what, A, B, A - B) lines of the comparison."""
    rows = [("episodes flown", str(r["flown"]["a"]), str(r["flown"]["b"]), f"{r['flown']['both']} flown in both")]
    for key, name in (("success", "success (spec bounds)"), ("success_project", "success (project bounds)")):
        p = r[key]
        rows.append((name, _rate_text(p["a"]), _rate_text(p["b"]), _diff_text(p)))
        rows.append(("  pairs", "", "", (f"both {p['both']}, only A {p['only_a']}, only B {p['only_b']}, "
                     f"neither {p['neither']} ({p['only_a'] + p['only_b']} discordant)")))
    s = r["sink_rate_mps"]
    wil = "-" if s["wilcoxon_p"] is None else f"{s['wilcoxon_p']:.3g}"
    rows.append(("sink p50 [m/s]", _n(s["a"]["p50"]), _n(s["b"]["p50"]),
                 f"median paired diff {_n(s['median_difference'], '+.3f')}, Wilcoxon p = {wil} ({s['pairs']} pairs)"))
    rows.append(("sink p95 [m/s]", _n(s["a"]["p95"]), _n(s["b"]["p95"]), ""))
    rows.append(("crashes (all episodes)", str(r["crashes"]["a"]), str(r["crashes"]["b"]),
                 f"{r['crashes']['a'] - r['crashes']['b']:+d}"))
    return rows


def format_comparison(result: dict[str, Any]) -> str:
    """The comparison as a side-by-side table for the terminal."""
    ha, hb = f"A: {result['a']['label']}", f"B: {result['b']['label']}"
    rows = _rows(result)
    widths = [max(len(x[i]) for x in [("", ha, hb, "A - B"), *rows]) for i in range(3)]
    line = "  ".join(f"{{:<{w}}}" for w in widths) + "  {}"
    lines = [(f"{result['episodes']} paired episodes; A = {result['a']['folder']} (spec {', '.join(result['a']['spec_hash'])}), "
             f"B = {result['b']['folder']} (spec {', '.join(result['b']['spec_hash'])})"),
             line.format("", ha, hb, "A - B (95 % CI)")]
    lines += [line.format(*row).rstrip() for row in rows]
    lines += [f"warning: {w}" for w in result["warnings"]]
    return "\n".join(lines)


def _markdown(r: dict[str, Any]) -> str:
    la, lb = r["a"]["label"], r["b"]["label"]
    lines = [f"# Campaign comparison: {la} vs {lb}", "",
             f"- A = `{r['a']['folder']}` (campaign {r['a']['name']!r}, spec {', '.join(r['a']['spec_hash'])})",
             f"- B = `{r['b']['folder']}` (campaign {r['b']['name']!r}, spec {', '.join(r['b']['spec_hash'])})",
             (f"- {r['episodes']} episodes, the same in both (index, seed, scenario, envelope values); "
             f"{r['flown']['both']} flown in both, over which the rates and pairs are counted"),
             ("- rates with Wilson 95 % intervals; A - B with Newcombe's (1998, method 10) 95 % interval for paired "
             "proportions and the exact McNemar p-value; sink rate over the episodes that touched down in both, "
             "with the Wilcoxon signed-rank p-value of the paired differences"), ""]
    lines += [f"- **warning:** {w}" for w in r["warnings"]]
    lines += ["", f"| | A: {la} | B: {lb} | A - B |", "|---|---|---|---|"]
    lines += ["| " + " | ".join(x.replace("|", "\\|") for x in row) + " |" for row in _rows(r)]
    outcomes = sorted(set(r["outcomes"]["a"]) | set(r["outcomes"]["b"]))
    lines += ["", "## Outcomes (all episodes)", "", "| outcome | A | B |", "|---|---|---|"]
    lines += [f"| {o} | {r['outcomes']['a'].get(o, 0)} | {r['outcomes']['b'].get(o, 0)} |" for o in outcomes]
    if r["sink_rate_mps"]["pairs"]:
        lines += ["", "![paired sink rates](compare_sink.png)"]
    return "\n".join(lines) + "\n"


def _plot_sink(r: dict[str, Any], a: np.ndarray, b: np.ndarray, path: Path) -> bool:
    ok = np.isfinite(a) & np.isfinite(b)
    if not ok.any():
        return False
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    a, b = a[ok], b[ok]
    n = a.size
    fig, ax = plt.subplots(figsize=(6.5, 6), constrained_layout=True)
    ax.scatter(a, b, s=14 if n < 300 else 6 if n < 3000 else 2, alpha=0.85 if n < 300 else 0.5 if n < 3000 else 0.3,
               lw=0, color="C0", label=f"{n} episodes touched down in both")
    ba, bb = r["a"]["bounds"]["sink_rate_mps"], r["b"]["bounds"]["sink_rate_mps"]
    hi = max(float(a.max()), float(b.max()), ba, bb) * 1.05
    lo = min(float(a.min()), float(b.min()), 0.0)
    ax.plot([lo, hi], [lo, hi], "k--", lw=1, label="y = x")
    same = ba == bb
    ax.axvline(ba, color="red", lw=1.2, label=f"sink bound ({ba:g} m/s)" if same else f"bound of A ({ba:g} m/s)")
    ax.axhline(bb, color="red", lw=1.2, ls="-" if same else ":", label=None if same else f"bound of B ({bb:g} m/s)")
    ax.set(xlim=(lo, hi), ylim=(lo, hi), aspect="equal", xlabel=f"A: {r['a']['label']} sink rate [m/s]",
           ylabel=f"B: {r['b']['label']} sink rate [m/s]", title="sink rate at touchdown, paired by episode")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="upper left")
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110)
    plt.close(fig)
    return True


def _write(out: Path, result: dict[str, Any], sink_a: np.ndarray, sink_b: np.ndarray) -> None:
    from landsim.io.report import write_json

    out.mkdir(parents=True, exist_ok=True)
    if not _plot_sink(result, sink_a, sink_b, out / "compare_sink.png") and (out / "compare_sink.png").is_file():
        (out / "compare_sink.png").unlink()  # from an earlier comparison into this folder
    write_atomic(out / "compare.md", _markdown(result).encode())
    write_json(out / "compare.json", result)
