"""Figure style of the studies: matplotlib's object API, no pyplot state (safe in job threads)."""

from __future__ import annotations

__all__ = ["new_figure"]


def new_figure(nrows: int = 1, ncols: int = 1, size=(8, 5), layout: str | None = "constrained", **kw):
    """A figure and its axes as a 2-D array (``squeeze=False``), constrained layout by default.

    ``layout=None``: no layout engine; the caller places the axes (``fig.subplots_adjust``).  A
    layout engine costs a second full draw in ``savefig`` (one to lay out, one to render), which
    on a figure with many axes and log-scale ticks is most of its saving time.
    """
    from matplotlib.figure import Figure

    fig = Figure(figsize=size, layout=layout)
    axes = fig.subplots(nrows, ncols, squeeze=False, **kw)
    return fig, axes
