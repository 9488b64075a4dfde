"""The failure search against uniform sampling, over several campaign seeds.

One search is one draw of a noisy extreme (the worst of N episodes, each with
its own turbulence and gusts), so a single comparison says little: this flies
``landsim.campaign.search.search_failures`` on a spec once per campaign seed
(the spec with only its ``seed`` changed) and prints, per seed and on
average, the worst margin and the number of failures (margin < 0) that the
TPE search and the same number of uniform draws found.

    python benchmarks/bench_search.py [--spec envelope-truth] [--trials 200] [--seeds 2026 1 2] [--workers 2]

(``--seeds 2026 1 2``: 2026 is ``campaigns/envelope-truth.toml``'s own seed,
the search in ``campaigns/results/search-envelope-truth``.)
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import tempfile
import time

from landsim.campaign.search import search_failures
from landsim.campaign.spec import load_spec


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--spec", default="envelope-truth")
    ap.add_argument("--trials", type=int, default=200)
    ap.add_argument("--seeds", type=int, nargs="+", default=[2026, 1, 2])
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    spec = load_spec(args.spec)
    print(f"failure search on {spec.name!r} ({spec.loop} loop): {args.trials} TPE trials vs {args.trials} uniform draws, "
          f"{args.workers} workers")
    print(f"{'campaign seed':>13}  {'worst, search':>13}  {'worst, uniform':>14}  {'failures s / u':>15}  {'search worse':>12}  {'wall s':>7}")
    worst_s, worst_u, fail_s, fail_u = [], [], [], []
    for seed in args.seeds:
        t0 = time.perf_counter()
        with tempfile.TemporaryDirectory() as tmp:
            r = search_failures(dataclasses.replace(spec, seed=seed), args.trials, tmp, workers=args.workers,
                                progress=False)
        s, u = r["methods"]["search"], r["methods"]["uniform"]
        worst_s.append(s["worst_margin"])
        worst_u.append(u["worst_margin"])
        fail_s.append(s["failures"])
        fail_u.append(u["failures"])
        print(f"{seed:>13}  {s['worst_margin']:>13.2f}  {u['worst_margin']:>14.2f}  {s['failures']:>7} / {u['failures']:<5}  "
              f"{'yes' if s['worst_margin'] <= u['worst_margin'] else 'no':>12}  {time.perf_counter() - t0:>7.1f}")
    wins = sum(a <= b for a, b in zip(worst_s, worst_u))
    print(f"{'mean':>13}  {statistics.mean(worst_s):>13.2f}  {statistics.mean(worst_u):>14.2f}  "
          f"{statistics.mean(fail_s):>7.1f} / {statistics.mean(fail_u):<5.1f}  {f'{wins} of {len(worst_s)}':>12}")


if __name__ == "__main__":
    main()
