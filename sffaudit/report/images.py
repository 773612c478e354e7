"""Matplotlib (Agg) figures -> inline base64 PNG data URIs for the self-contained HTML page."""

from __future__ import annotations

import base64
import io

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure


def new_figure(width_in: float, height_in: float) -> Figure:
    """A figure not registered with pyplot's global figure manager (no state leaks). Margins
    are set by the caller (`subplots_adjust`): a layout engine costs more than the drawing."""
    fig = Figure(figsize=(width_in, height_in))
    FigureCanvasAgg(fig)
    return fig


def png_data_uri(fig: Figure, dpi: int = 110) -> str:
    """Render `fig` to PNG and return a `data:image/png;base64,...` URI (the figure stays
    usable, so one figure can be redrawn for several pictures)."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, facecolor="white")
    return "data:image/png;base64," + base64.b64encode(buf.getvalue()).decode("ascii")
