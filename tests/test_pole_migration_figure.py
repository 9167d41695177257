"""figures/pole_migration.png (issue 10): one colour per mode in every panel, every point inside its
axes, labelled colourbars, a symmetric imaginary range on every pole-map panel."""

from __future__ import annotations

import matplotlib.colors as mcolors
import numpy as np
import pytest

import model
from studies import pole_migration as pm


@pytest.fixture(scope="module")
def fig_and_data(paper_config):
    p = model.Parameters.from_config(paper_config)
    df = pm.compute(p, pm.STUDY.settings(paper_config))
    fig = pm.figure(df, p)
    yield fig, df
    import matplotlib.pyplot as plt

    plt.close(fig)


@pytest.fixture(scope="module")
def paper_config():
    import yaml

    from conftest import PAPER_YAML

    return yaml.safe_load(PAPER_YAML.read_text())


def _panels(fig, n):
    """The 3 x n plot axes (colourbars excluded), row by row."""
    axes = [ax for ax in fig.axes if ax.get_label() != "<colorbar>"]
    assert len(axes) == 3 * n
    return np.array(axes).reshape(3, n)


def test_one_colour_per_mode_in_every_panel(fig_and_data):
    fig, df = fig_and_data
    params = list(dict.fromkeys(df["parameter"]))
    panels = _panels(fig, len(params))
    seen = {}
    for ax in panels[1]:                       # decay-rate lines, labelled by mode
        for line in ax.get_lines():
            if line.get_label() in pm.MODE_STYLE:
                seen.setdefault(line.get_label(), set()).add(mcolors.to_hex(line.get_color()))
    for ax in panels[0]:                       # pole maps: edge colour = mode
        for coll in ax.collections:
            if coll.get_label() in pm.MODE_STYLE:
                seen.setdefault(coll.get_label(), set()).update(mcolors.to_hex(c) for c in coll.get_edgecolor())
    assert {"electrical", "electromechanical", "electrochemical"} <= set(seen)
    for mode, colours in seen.items():
        assert colours == {mcolors.to_hex(pm.MODE_STYLE[mode][0])}, mode
    assert len({next(iter(c)) for c in seen.values()}) == len(seen)      # and the modes differ


def test_every_point_is_inside_its_axes(fig_and_data):
    fig, df = fig_and_data
    params = list(dict.fromkeys(df["parameter"]))
    panels = _panels(fig, len(params))
    for col, name in enumerate(params):
        g = df[df["parameter"] == name]
        top = panels[0, col]
        (x0, x1), (y0, y1) = top.get_xlim(), top.get_ylim()
        assert x0 < g["real"].min() and g["real"].max() < x1, name
        assert y0 == -y1 and y1 > g["imag"].abs().max(), name          # symmetric, nothing clipped
        for ax in panels[1:, col]:
            lo, hi = ax.get_xlim()
            assert lo < g["value"].min() and g["value"].max() < hi, name   # e.g. Rs = 0.32 not on the edge


def test_colourbars_are_labelled(fig_and_data):
    fig, df = fig_and_data
    bars = [ax for ax in fig.axes if ax.get_label() == "<colorbar>"]
    assert len(bars) == df["parameter"].nunique()
    for ax, name in zip(bars, dict.fromkeys(df["parameter"])):
        assert name in ax.get_ylabel(), ax.get_ylabel()


def test_pole_map_tick_labels_do_not_overlap(fig_and_data):
    # the symlog real axis of the top row: a label per decade overlapped; every label must stand apart
    fig, df = fig_and_data
    fig.canvas.draw()
    for ax in _panels(fig, len(dict.fromkeys(df["parameter"])))[0]:
        boxes = [t.get_window_extent() for t in ax.get_xticklabels() if t.get_visible() and t.get_text()]
        assert len(boxes) >= 3
        boxes.sort(key=lambda b: b.x0)
        for a, b in zip(boxes, boxes[1:]):
            assert a.x1 < b.x0, (a, b)
