"""The shells' input and output: run reports (:mod:`~landsim.io.report`), the
paper's experiments (:mod:`~landsim.io.reproduce`), Rerun recordings
(:mod:`~landsim.io.recorder`, with :mod:`~landsim.io.scene` and
:mod:`~landsim.io.encoder`) and their replay (:mod:`~landsim.io.replay`).

Rerun is imported by the recording modules only; the core never imports this
package.
"""
