"""Drawing style shared by every report figure, and the one lazy matplotlib import.

matplotlib is the optional ``plot`` extra. :func:`matplotlib_modules` imports it
on first use and turns a missing install into a one-line
:class:`~gcsplan.errors.ExportError`; nothing else in :mod:`gcsplan.report`
imports it at module level. Figures are drawn on an Agg canvas (no pyplot, no
global state) so reports can be made from threads and servers.

UAV colours come from Paul Tol's "muted" qualitative scheme, which stays
distinguishable under the common colour-vision deficiencies; its sand tone is
left out because challenging zones are shaded orange. Past eight UAVs the
colours repeat with a marker shape added along the line, which keeps up to
24 UAVs apart.
"""

from __future__ import annotations

import os
import tempfile
from dataclasses import dataclass
from pathlib import Path
from types import SimpleNamespace
from typing import Any

from ..errors import ExportError

__all__ = [
    "BUILDING_EDGE",
    "BUILDING_FACE",
    "NO_FLY_EDGE",
    "UAV_COLOURS",
    "ZONE_EDGE",
    "ZONE_FACE",
    "UavStyle",
    "matplotlib_modules",
    "new_figure",
    "save_figure",
    "uav_style",
]

UAV_COLOURS = (
    "#332288",  # indigo
    "#44AA99",  # teal
    "#CC6677",  # rose
    "#117733",  # green
    "#88CCEE",  # cyan
    "#882255",  # wine
    "#999933",  # olive
    "#AA4499",  # purple
)
"""Paul Tol's muted scheme without sand, in an order that keeps neighbours apart."""

_MARKERS = ("", "o", "s")

BUILDING_FACE = "#b4b4b4"
BUILDING_EDGE = "#6e6e6e"
ZONE_FACE = "#f4a259"
ZONE_EDGE = "#b35806"
NO_FLY_EDGE = "#b2182b"


@dataclass(frozen=True)
class UavStyle:
    """How one UAV is drawn: line colour and an optional marker repeated along the line."""

    colour: str
    marker: str

    def line_kwargs(self, n_points: int) -> dict[str, Any]:
        """Keyword arguments of ``Axes.plot`` for a line of ``n_points`` points."""
        kw: dict[str, Any] = {"color": self.colour}
        if self.marker:
            kw.update(
                marker=self.marker,
                markevery=max(1, n_points // 12),
                markersize=4.5,
                markerfacecolor="white",
                markeredgecolor=self.colour,
            )
        return kw


def uav_style(index: int) -> UavStyle:
    """The style of the UAV at position ``index`` (0-based) of the plan."""
    if index < 0:
        raise ValueError(f"index: expected >= 0, got {index}")
    colour = UAV_COLOURS[index % len(UAV_COLOURS)]
    marker = _MARKERS[(index // len(UAV_COLOURS)) % len(_MARKERS)]
    return UavStyle(colour, marker)


def matplotlib_modules() -> SimpleNamespace:
    """matplotlib's pieces the report uses, imported on first call.

    Raises
    ------
    ExportError
        matplotlib is not installed (it is the optional ``plot`` extra).
    """
    try:
        import matplotlib
        import matplotlib.collections
        import matplotlib.lines
        import matplotlib.patches
        import matplotlib.path
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
        from mpl_toolkits.mplot3d import art3d
    except ImportError:
        raise ExportError(
            "the mission report needs matplotlib, the optional 'plot' extra: "
            "pip install 'gcsplan[plot]'"
        ) from None
    return SimpleNamespace(
        matplotlib=matplotlib,
        collections=matplotlib.collections,
        lines=matplotlib.lines,
        patches=matplotlib.patches,
        path=matplotlib.path,
        Figure=Figure,
        FigureCanvasAgg=FigureCanvasAgg,
        art3d=art3d,
    )


def new_figure(width: float, height: float) -> Any:
    """A matplotlib Figure of ``width`` x ``height`` inches on its own Agg canvas."""
    mpl = matplotlib_modules()
    fig = mpl.Figure(figsize=(width, height), dpi=100)
    mpl.FigureCanvasAgg(fig)
    return fig


def save_figure(fig: Any, path: str | os.PathLike[str], dpi: int = 130) -> Path:
    """Write ``fig`` as a PNG at ``path`` atomically (temporary name, then rename), readable
    like any file the user creates (the temporary file's private mode is not kept)."""
    target = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            fig.savefig(fh, format="png", dpi=dpi, bbox_inches="tight", pad_inches=0.15)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, target)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return target
