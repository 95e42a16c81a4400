"""gcsplan: navigation-aware multi-UAV mission planning for mixed GNSS coverage.

Geodata in, :class:`~gcsplan.planning.model.FleetPlan` out. This package knows
nothing of MAVLink; :mod:`mission_export` turns a FleetPlan into autopilot
artefacts.
"""

from __future__ import annotations

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("gcsplan")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0.0.0+unknown"

__all__ = ["__version__"]
