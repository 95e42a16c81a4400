"""Mission reports: tables and figures of a FleetPlan.

:func:`~gcsplan.report.write.write_report` writes ``report.md`` with the top
view, 3D view and speed figures (the paper's Figures 14-16), the per-UAV table,
the zone table (the paper's Table 1), the limits, the separation and the compute
time per stage. matplotlib (the ``plot`` extra) is imported only when a figure
is drawn; the tables need only numpy.
"""

from __future__ import annotations

from .write import write_report

__all__ = ["write_report"]
