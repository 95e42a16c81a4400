"""The progress bar (terminal and plain) and the map's optional dependency."""

from __future__ import annotations

import io
import sys
from datetime import UTC, datetime

import pytest

from gcsplan.errors import GnssError
from gcsplan.gnss.progress import ProgressBar
from gcsplan.gnss.visibility import VisibilityParams
from gcsplan.gnss.zones import analyse


class _Tty(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_plain_progress_writes_a_few_whole_lines():
    """Not a terminal: at most five lines (0, 25, 50, 75, 100 %), no carriage returns."""
    out = io.StringIO()
    bar = ProgressBar("gnss", out)
    for k in range(41):
        bar(k, 40, f"step {k}")
    lines = out.getvalue().splitlines()
    assert "\r" not in out.getvalue()
    assert [line.split()[1] for line in lines] == ["0%", "25%", "50%", "75%", "100%"]


def test_terminal_progress_redraws_one_line():
    """On a terminal the bar redraws in place and ends with one newline when done."""
    out = _Tty()
    bar = ProgressBar("gnss", out)
    for k in range(11):
        bar(k, 10, "satellite")
    text = out.getvalue()
    assert text.count("\r") == 11 and text.count("\n") == 1 and text.endswith("\n")
    assert "[" + "#" * bar.width + "]" in text


def test_map_without_matplotlib_is_a_clear_error(monkeypatch, scenario_factory, tmp_path):
    """With matplotlib missing, plot_analysis raises GnssError naming the 'plot' extra."""
    from gcsplan.gnss.plot import plot_analysis

    scenario = scenario_factory(bounds=(-10.0, -10.0, 10.0, 10.0))
    a = analyse(
        scenario, datetime(2026, 6, 1, tzinfo=UTC), VisibilityParams(spacing=5.0, levels=(10.0,))
    )
    monkeypatch.setitem(sys.modules, "matplotlib", None)
    with pytest.raises(GnssError, match=r"pip install 'gcsplan\[plot\]'"):
        plot_analysis(a, tmp_path / "map.png")
    assert not list(tmp_path.iterdir())
