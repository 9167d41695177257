"""Figure style of the studies: matplotlib's object API, no pyplot state (safe in job threads)."""

from __future__ import annotations

__all__ = ["new_figure"]


def new_figure(nrows: int = 1, ncols: int = 1, size=(8, 5), **kw):
    """A constrained-layout figure and its axes as a 2-D array (``squeeze=False``)."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=size, layout="constrained")
    axes = fig.subplots(nrows, ncols, squeeze=False, **kw)
    return fig, axes
