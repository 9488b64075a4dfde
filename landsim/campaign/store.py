"""A campaign's results on disk: one Parquet row per episode, written as the
campaign goes, so that a killed campaign loses at most the last few seconds
and ``--resume`` can pick up where it stopped.

Layout of the output folder::

    campaign.json          spec hash, code hash, episode count, landsim version, started, the last run
    spec.toml              the spec as given (its text)
    parts/part-*.parquet   rows as they arrive (each file written to a temporary name, then renamed)
    episodes.parquet       at the end: every row, one per index, sorted (the parts are then removed)

Why Parquet: typed columns (a float stays a float, NaN stays NaN), one file
that pandas, polars, DuckDB and pyarrow read directly, and pyarrow is already
installed with rerun-sdk. Reading takes every part and ``episodes.parquet``
and keeps one row per index (the first), so a part written twice (a kill
between writing ``episodes.parquet`` and removing the parts) never counts an
episode twice.
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path
from typing import Any

import pyarrow as pa
import pyarrow.parquet as pq

from landsim.version import __version__
from landsim.campaign.episode import COLUMNS, code_hash, param_column
from landsim.campaign.spec import CampaignSpec
from landsim.fileio import atomic_path, write_atomic

__all__ = ["ResultStore", "CampaignExistsError", "read_results", "read_meta", "folder_spec", "schema"]

_ARROW = {"int64": pa.int64(), "float64": pa.float64(), "string": pa.string(), "bool": pa.bool_()}


class CampaignExistsError(ValueError):
    """The output folder holds another campaign, or this one without ``--resume``."""


def schema(spec: CampaignSpec) -> pa.Schema:
    """The row schema of ``spec``'s results: the fixed columns, with the
    envelope's ``p.KEY`` columns after ``seed``."""
    params = []
    for r in spec.envelope:
        if r.is_set:
            v = r.values[0]
            t = pa.string() if isinstance(v, str) else pa.int64() if isinstance(v, int) else pa.float64()
        else:
            t = pa.int64() if r.integer else pa.float64()
        params.append(pa.field(param_column(r.key), t))
    fixed = [pa.field(k, _ARROW[t]) for k, t in COLUMNS.items()]
    return pa.schema(fixed[:3] + params + fixed[3:])


def read_meta(out_dir: str | os.PathLike) -> dict[str, Any]:
    """A campaign folder's ``campaign.json``."""
    return json.loads((Path(out_dir) / "campaign.json").read_text())


def folder_spec(out_dir: str | os.PathLike) -> CampaignSpec:
    """The spec of a campaign folder: its copy of the spec's text, with the
    paths in it read relative to where the spec was (``campaign.json``'s ``source``).

    Raises:
        CampaignSpecError: the copy no longer validates (e.g. a base scenario file moved).
        OSError: no campaign.json or spec.toml.
    """
    from landsim.campaign.spec import spec_from_text

    out = Path(out_dir)
    meta = read_meta(out)
    return spec_from_text((out / "spec.toml").read_text(encoding="utf-8"), name=meta.get("name", out.name),
                          source=meta.get("source", ""), where=str(out / "spec.toml"))


def read_results(out_dir: str | os.PathLike) -> pa.Table:
    """Every row of a campaign folder (finished or not), one per index, sorted by index."""
    out = Path(out_dir)
    files = ([out / "episodes.parquet"] if (out / "episodes.parquet").is_file() else []) + sorted(
        (out / "parts").glob("part-*.parquet"))
    if not files:
        raise FileNotFoundError(f"no results in {out} (no episodes.parquet, no parts/)")
    tables = [pq.read_table(f) for f in files]
    table = pa.concat_tables(tables, promote_options="default")
    index = table.column("index").to_pylist()
    seen: set[int] = set()
    keep = []
    for i, v in enumerate(index):
        if v not in seen:
            seen.add(v)
            keep.append(i)
    table = table.take(keep)
    return table.sort_by("index")


class ResultStore:
    """The results folder of one campaign (see the module docstring).

    Args:
        out_dir: the folder (created if missing).
        spec: the campaign.
        resume: continue a campaign already in ``out_dir`` (same spec hash).
        flush_s / flush_rows: write a part when this long has passed or this
            many rows are waiting, whichever comes first (``flush_s`` default:
            ``$LANDSIM_CAMPAIGN_FLUSH_S``, else 5 s).

    Raises:
        CampaignExistsError: ``out_dir`` holds a campaign and ``resume`` is
            false, or holds a different campaign (another spec hash).
    """

    def __init__(self, out_dir: str | os.PathLike, spec: CampaignSpec, *, resume: bool = False,
                 flush_s: float | None = None, flush_rows: int = 500):
        self.out = Path(out_dir)
        self.spec = spec
        self.schema = schema(spec)
        if flush_s is None:  # the environment may set it (the tests write a part per row)
            flush_s = float(os.environ.get("LANDSIM_CAMPAIGN_FLUSH_S", "5"))
        self.flush_s, self.flush_rows = flush_s, flush_rows
        meta_path = self.out / "campaign.json"
        if meta_path.is_file():
            meta = json.loads(meta_path.read_text())
            if meta.get("spec_hash") != spec.content_hash:
                raise CampaignExistsError(
                    f"--out {self.out} holds another campaign ({meta.get('name')!r}, spec {meta.get('spec_hash')}; this "
                    f"spec is {spec.content_hash}): give another --out folder")
            if meta.get("code_hash") not in (None, code_hash()):
                raise CampaignExistsError(
                    f"--out {self.out}: landsim's code changed since this campaign started (code {meta.get('code_hash')}, "
                    f"now {code_hash()}), so its rows would mix two versions: give another --out folder")
            if not resume:
                raise CampaignExistsError(
                    f"--out {self.out} already holds this campaign: pass --resume to fly what is missing, "
                    "or give another --out folder")
        elif self.out.exists() and any(self.out.iterdir()):
            raise CampaignExistsError(f"--out {self.out} is a folder with other files in it: give a new or empty folder")
        (self.out / "parts").mkdir(parents=True, exist_ok=True)
        if not meta_path.is_file():
            write_atomic(self.out / "spec.toml", spec.text.encode() if spec.text else b"")
            write_atomic(meta_path, (json.dumps({
                "name": spec.name, "spec_hash": spec.content_hash, "code_hash": code_hash(), "episodes": spec.episode_count(),
                "landsim_version": __version__, "started": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
                "source": spec.source,
            }, indent=2) + "\n").encode())
        self._pending: list[dict[str, Any]] = []
        self._last_flush = time.monotonic()
        self._seq = len(list((self.out / "parts").glob("part-*.parquet")))

    def done(self) -> set[int]:
        """Indices of the episodes with a row on disk."""
        try:
            return set(read_results(self.out).column("index").to_pylist())
        except FileNotFoundError:
            return set()

    def add(self, row: dict[str, Any]) -> None:
        self._pending.append(row)
        if len(self._pending) >= self.flush_rows or time.monotonic() - self._last_flush >= self.flush_s:
            self.flush()

    def flush(self) -> None:
        """Write the waiting rows as a new part (nothing if none wait)."""
        self._last_flush = time.monotonic()
        if not self._pending:
            return
        table = pa.Table.from_pylist(self._pending, schema=self.schema)
        while True:
            path = self.out / "parts" / f"part-{self._seq:06d}-{os.getpid()}.parquet"
            self._seq += 1
            if not path.exists():
                break
        with atomic_path(path) as tmp:
            pq.write_table(table, tmp, compression="zstd")
        self._pending = []

    def finish(self, run: dict[str, Any] | None = None) -> pa.Table:
        """Flush, gather every row into ``episodes.parquet`` and remove the
        parts; ``run`` (wall time, backend, workers, ...) is kept in
        campaign.json as ``last_run`` (a report written again later shows it).
        Returns the table."""
        self.flush()
        if run is not None:
            meta = read_meta(self.out)
            write_atomic(self.out / "campaign.json", (json.dumps({**meta, "last_run": run}, indent=2) + "\n").encode())
        table = read_results(self.out)
        with atomic_path(self.out / "episodes.parquet") as tmp:
            pq.write_table(table, tmp, compression="zstd")
        for p in (self.out / "parts").glob("part-*.parquet"):
            p.unlink()
        return table
