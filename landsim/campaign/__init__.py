"""Monte Carlo campaigns: many seeded episodes over an envelope of scenarios,
flown on a local process pool or on Ray, stored as Parquet rows, reported
with confidence intervals, compared pairwise, and searched for failures.

    python -m landsim campaign quick --out runs/quick        # campaigns/quick.toml
    python -m landsim campaign SPEC.toml --workers 8 --backend ray --address auto
    python -m landsim campaign --compare runs/a runs/b

Rooms: :mod:`~landsim.campaign.spec` (the TOML schema and the episodes),
:mod:`~landsim.campaign.episode` (one episode -> one row),
:mod:`~landsim.campaign.backends` (local pool, Ray),
:mod:`~landsim.campaign.store` (Parquet rows, resume),
:mod:`~landsim.campaign.run` (the driver), :mod:`~landsim.campaign.report`
(report.md, plots, summary.json, worst cases), :mod:`~landsim.campaign.compare`
(two campaigns on the same episodes) and :mod:`~landsim.campaign.search`
(the failure search).
"""
