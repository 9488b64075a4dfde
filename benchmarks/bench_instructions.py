"""Instructions per episode of this checkout against another git revision, counted by callgrind.

Wall-clock ratios on this shared 2-core machine move by 10 % and more from run
to run; instruction counts do not (valgrind's callgrind counts the same total
for the same binary, inputs and environment, whatever else the machine does).
For each loop -- the core loop on the truth, and the fast-mode estimation loop
(IMU, GNSS, baro, fast-mode vision fixes, filter) -- it flies the ``nominal``
episode once and ``--episodes`` + 1 times in fresh processes under callgrind,
for this checkout and for ``--against`` (checked out into a temporary git
worktree), and prints the instructions of one episode (the difference over
the extra episodes, so start-up and imports cancel) and their ratio.

Repeatability: with PYTHONHASHSEED fixed (as here) one process's count still
moves by about 1 % between runs (measured 2,008-2,026 M for two truth-loop
episodes), so the per-episode figure of one extra episode is good to a few
per cent; more ``--episodes`` divide that.

    python benchmarks/bench_instructions.py [--against REV] [--episodes 3] [--loops truth estimate]

Needs valgrind (Debian: ``apt-get install valgrind``). Slow: a truth-loop
episode takes about 5 s under callgrind, an estimation-loop episode about a
minute (the defaults take about 25 minutes; ``--loops truth`` about 2).
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]

#: What one process flies: `n` nominal episodes of one loop.
_EPISODES = """
import sys
from landsim.controllers import load_controller
from landsim.scenario import load_scenario
from landsim.sim import Simulation
n, loop = int(sys.argv[1]), sys.argv[2]
kwargs = {} if loop == "truth" else dict(camera="frames", navigation="estimate")
controller = load_controller("baseline")
for _ in range(n):
    Simulation(load_scenario("nominal"), seed=0, **kwargs).run(controller)
"""


def _instructions(src: Path, episodes: int, loop: str, script: Path) -> int:
    """Instructions of a process flying ``episodes`` episodes with the package in ``src``."""
    with tempfile.TemporaryDirectory() as tmp:
        env = dict(os.environ, PYTHONPATH=str(src), MPLBACKEND="Agg", PYTHONHASHSEED="0")
        proc = subprocess.run(
            ["valgrind", "--tool=callgrind", f"--callgrind-out-file={tmp}/out", sys.executable, str(script), str(episodes), loop],
            cwd=src, env=env, capture_output=True, text=True,
        )
    m = re.search(r"Collected : (\d+)", proc.stderr)
    if proc.returncode != 0 or m is None:
        raise RuntimeError(f"callgrind run failed in {src}:\n{proc.stderr[-2000:]}")
    return int(m.group(1))


def per_episode(src: Path, loop: str, extra: int, script: Path) -> float:
    return (_instructions(src, 1 + extra, loop, script) - _instructions(src, 1, loop, script)) / extra


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--against", default="HEAD~1", help="git revision to compare with (default: HEAD~1)")
    ap.add_argument("--episodes", type=int, default=3, help="extra episodes per count (default 3)")
    ap.add_argument("--loops", nargs="+", default=["truth", "estimate"], choices=["truth", "estimate"])
    args = ap.parse_args(argv)
    if shutil.which("valgrind") is None:
        print("bench_instructions: valgrind is not installed (apt-get install valgrind)", file=sys.stderr)
        return 2
    if args.episodes < 1:
        print("bench_instructions: --episodes must be >= 1", file=sys.stderr)
        return 2
    with tempfile.TemporaryDirectory() as tmp:
        other = Path(tmp) / "other"
        rev = subprocess.run(["git", "-C", str(REPO), "rev-parse", "--short", args.against], capture_output=True, text=True)
        if rev.returncode != 0:
            print(f"bench_instructions: --against {args.against}: not a revision of this repository", file=sys.stderr)
            return 2
        subprocess.run(["git", "-C", str(REPO), "worktree", "add", "--detach", "-f", str(other), args.against],
                       check=True, capture_output=True)
        script = Path(tmp) / "episodes.py"
        script.write_text(_EPISODES)
        try:
            print(f"instructions per nominal episode (callgrind), this checkout vs {args.against} ({rev.stdout.strip()})")
            for loop in args.loops:
                mine = per_episode(REPO, loop, args.episodes, script)
                theirs = per_episode(other, loop, args.episodes, script)
                print(f"  {loop:<9} this {mine / 1e6:9.1f} M   {args.against} {theirs / 1e6:9.1f} M   ratio {mine / theirs:.4f}")
        finally:
            subprocess.run(["git", "-C", str(REPO), "worktree", "remove", "--force", str(other)], capture_output=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
