"""Tests of model.sweep_modes: the modes of the unified model for every row of a parameter table,
batched, against model.modes set by set (the same code path: model.modes is the batch of one),
against model.sweep_poles (the same eigenvalues, bit for bit), and the pole-migration study built on it.

No timing here: the speed comparison is benchmarks/sweep_poles.py.
"""

from __future__ import annotations

import sys
import warnings

import numpy as np
import pandas as pd
import pytest

import model
from model.analysis.modes import drivetrain_damping_ratio
from studies import pole_migration
from studies.common import with_units

NUMERIC = ["real", "imag", "natural_freq_rad_s", "damping_ratio", "time_constant_s"]
PARTICIPATION = [f"participation_{s}" for s in model.STATES]
#: the module (``model.modes`` is the function)
modes_module = sys.modules["model.analysis.modes"]


def _random_table(n: int, seed: int) -> pd.DataFrame:
    """Every parameter within -70 %/+70 % of the paper's, La over 2.5 decades and a share of Rs = 0
    (sets with a complex drivetrain pair and sets with two real poles), a few with Kt != Kv."""
    rng = np.random.default_rng(seed)
    cols = {k: v * rng.uniform(0.3, 1.7, n) for sec in ("battery", "drivetrain")
            for k, v in model.core.parameters.PAPER[sec].items()}
    cols["La"] = 1e-3 * 10 ** rng.uniform(-1.0, 1.5, n)
    cols["Rs"] = np.where(rng.uniform(size=n) < 0.25, 0.0, cols["Rs"])
    cols["Kv"] = np.where(rng.uniform(size=n) < 0.1, cols["Kv"], cols["Kt"])
    return pd.DataFrame(cols)


def _one_set(table: pd.DataFrame, i: int, base: model.Parameters) -> model.Parameters:
    return base.replace(**{k: float(table[k].iat[i]) for k in table.columns})


def _unified(p: model.Parameters, formulation: str):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", model.ParameterWarning)      # the Kt != Kv sets
        return model.unified(p, formulation)


@pytest.mark.parametrize("formulation", ["paper", "thevenin"])
def test_sweep_modes_equals_modes_set_by_set(paper_params, formulation):
    table = _random_table(150, seed=11 if formulation == "paper" else 12)
    got = model.sweep_modes(table, formulation)
    assert len(got) == 4 * len(table)
    assert got["set"].tolist() == np.repeat(np.arange(len(table)), 4).tolist()
    n_complex = n_override = 0
    for i, g in got.groupby("set"):
        ref = model.modes(_unified(_one_set(table, i, paper_params), formulation))
        g = g.drop(columns="set").reset_index(drop=True)
        # same columns, same dtypes, same order of rows, same labels
        assert list(g.columns) == list(ref.columns)
        assert dict(g.dtypes) == dict(ref.dtypes)
        for col in ("model", "mode", "dominant_state"):
            assert g[col].tolist() == ref[col].tolist(), (i, col)
        # values: to rounding (the two build the same A by different sums, ~1 ulp apart)
        scale = float(np.abs(ref["natural_freq_rad_s"]).max())
        for col in NUMERIC:
            np.testing.assert_allclose(g[col], ref[col], rtol=1e-9, atol=1e-12 * scale, equal_nan=True,
                                       err_msg=f"set {i}, {col}")
        np.testing.assert_allclose(g[PARTICIPATION], ref[PARTICIPATION], rtol=0, atol=1e-9, err_msg=f"set {i}")
        n_complex += bool((ref["imag"] != 0).any())
        n_override += bool(((ref["mode"] == "electromechanical") & (ref["dominant_state"] == "ia")).any())
    assert 0 < n_complex < len(table)          # both complex and real drivetrain pairs are covered
    assert n_override > 0                      # and the coupled-pair rule (ia-dominated, labelled electromechanical)


def test_sweep_modes_eigenvalues_are_sweep_poles_bit_for_bit():
    table = _random_table(500, seed=5)
    for formulation in ("paper", "thevenin"):
        got = model.sweep_modes(table, formulation)
        lam = (got["real"] + 1j * got["imag"]).to_numpy().reshape(-1, 4)
        np.testing.assert_array_equal(np.sort(lam, axis=1), model.sweep_poles(table, formulation))
        # the SOC pole is exactly 0, with blank damping and time constant, and SOC takes no part elsewhere
        soc = got[got["mode"] == "energy (SOC)"]
        assert len(soc) == len(table) and (soc["real"] == 0).all() and (soc["imag"] == 0).all()
        assert soc["damping_ratio"].isna().all() and soc["time_constant_s"].isna().all()
        np.testing.assert_array_equal(got["participation_SOC"], (got["mode"] == "energy (SOC)").astype(float))
        # modes() order within a set: fastest first, the positive imaginary part first in a pair
        re = got["real"].to_numpy().reshape(-1, 4)
        im = got["imag"].to_numpy().reshape(-1, 4)
        assert np.all(np.diff(re, axis=1) >= 0)
        pair = (np.diff(re, axis=1) == 0) & (im[:, :-1] != 0)
        assert pair.any() and np.all(im[:, :-1][pair] > 0) and np.all(im[:, 1:][pair] == -im[:, :-1][pair])
        np.testing.assert_allclose(got[PARTICIPATION].sum(axis=1), 1.0, rtol=1e-13)


def test_sweep_modes_is_independent_of_the_chunking(monkeypatch):
    table = _random_table(40, seed=8)
    whole = model.sweep_modes(table)
    monkeypatch.setattr(sys.modules["model.analysis.sweeps"], "SWEEP_CHUNK", 7)
    pd.testing.assert_frame_equal(model.sweep_modes(table), whole, check_exact=False, rtol=1e-13, atol=1e-15)


def test_modes_and_sweep_modes_share_one_label_rule(paper_params, monkeypatch):
    """Replace the label rule once (model.analysis.modes._labels): both the single-system and the batched
    table change with it; so the two cannot drift apart."""

    def marked(lam, P, states):
        mode, dominant = original(lam, P, states)
        return np.array([f"rule:{m}" for m in mode.ravel()], dtype=object).reshape(mode.shape), dominant

    original = modes_module._labels
    monkeypatch.setattr(modes_module, "_labels", marked)
    assert model.modes(model.unified(paper_params))["mode"].str.startswith("rule:").all()
    assert model.sweep_modes(pd.DataFrame({"Rs": [0.0, 0.04]}))["mode"].str.startswith("rule:").all()
    # and participation_factors is the same computation as the table's participation columns
    monkeypatch.undo()
    lam, P = modes_module.participation_factors(np.asarray(model.unified(paper_params).A))
    df = model.modes(model.unified(paper_params))
    for i, l in enumerate(lam):
        j = int(np.argmin(np.abs(df["real"] + 1j * df["imag"] - l)))
        np.testing.assert_array_equal(df.loc[j, PARTICIPATION].to_numpy(float), P[:, i])


def test_sweep_modes_defaults_base_and_shapes(paper_params):
    # no column: one set, the paper's (as sweep_poles); a column: the others from base
    one = model.sweep_modes({})
    ref = model.modes(model.unified(paper_params))
    assert one["set"].tolist() == [0, 0, 0, 0]
    assert one["mode"].tolist() == ref["mode"].tolist() == ["electrical", "electromechanical", "electrochemical",
                                                            "energy (SOC)"]
    np.testing.assert_allclose(one["real"], ref["real"], rtol=1e-12)
    base = paper_params.replace(Ra=0.02, Jeq=3.0)
    got = model.sweep_modes(pd.DataFrame({"Cth": [0.1, 5000.0]}), "thevenin", base=base)
    for i, cth in enumerate((0.1, 5000.0)):
        ref = model.modes(model.unified(base.replace(Cth=cth), "thevenin"))
        g = got[got["set"] == i]
        assert g["mode"].tolist() == ref["mode"].tolist()
        assert g["model"].tolist() == ["unified_thevenin"] * 4
        np.testing.assert_allclose(g["real"], ref["real"], rtol=1e-9, atol=1e-14)
    # an empty table: no rows, the same columns
    empty = model.sweep_modes(pd.DataFrame({"Rs": np.zeros(0)}))
    assert len(empty) == 0 and list(empty.columns) == ["set"] + list(ref.columns)


def test_drivetrain_pair_from_one_set_of_a_sweep(paper_params):
    table = _random_table(60, seed=21)
    got = model.sweep_modes(table)
    for i, g in got.groupby("set"):
        expected = drivetrain_damping_ratio(_unified(_one_set(table, i, paper_params), "paper"))
        assert drivetrain_damping_ratio(None, g) == pytest.approx(expected, rel=1e-9)


@pytest.mark.parametrize("column,values,match", [
    ("Cth", [1.0, 2.0, -1.0], r"battery.Cth \(row 2\) = -1.0: must be > 0"),
    ("Rs", [0.0, -0.01], r"battery.Rs \(row 1\) = -0.01: must be >= 0"),
    ("La", [1e-3, 2e-3, 3e-3, np.nan], r"drivetrain.La \(row 3\) = nan"),
    ("Beq", [np.inf], r"drivetrain.Beq \(row 0\) = inf"),
])
def test_sweep_modes_validation_names_the_column_and_the_row(column, values, match):
    with pytest.raises(model.ParameterError, match=match):
        model.sweep_modes(pd.DataFrame({column: values}))
    with pytest.raises(model.ParameterError, match=match):          # the same rules as sweep_poles
        model.sweep_poles(pd.DataFrame({column: values}))


def test_sweep_modes_rejects_unknown_columns_and_formulations():
    with pytest.raises(model.ParameterError, match="Cht.*did you mean 'Cth'"):
        model.sweep_modes(pd.DataFrame({"Cht": [1.0]}))
    with pytest.raises(model.ParameterError, match="not a sweep parameter"):
        model.sweep_modes({"SOC": [1.0]})
    with pytest.raises(ValueError, match="formulation"):
        model.sweep_modes({"Rs": [0.04]}, "series")


def test_pole_migration_equals_the_per_system_computation(paper_params, paper_config):
    """studies.pole_migration.compute (one sweep_modes call per swept parameter) against what it
    computed before: one model.unified system and one model.modes table per value."""
    settings = pole_migration.STUDY.settings(paper_config)
    settings = {**settings, "Rs_Ohm": [*settings["Rs_Ohm"], 0.001, 0.002]}     # around the pair's split
    got = pole_migration.compute(paper_params, settings)
    frames = []
    for key, (symbol, unit) in pole_migration.SWEEPS.items():
        for value in settings[key]:
            sys = model.unified(paper_params.replace(**{symbol: value}), "paper")
            m = with_units(model.modes(sys, "unified"))
            m["drivetrain_damping_ratio"] = drivetrain_damping_ratio(sys)
            m.insert(0, "value", float(value))
            m.insert(0, "unit", unit)
            m.insert(0, "parameter", symbol)
            frames.append(m[pole_migration.COLUMNS])
    ref = pd.concat(frames, ignore_index=True)
    assert list(got.columns) == list(ref.columns) and len(got) == len(ref)
    for col in ref.columns:
        if ref[col].dtype.kind == "f":
            scale = float(np.nanmax(np.abs(ref[col])))
            np.testing.assert_allclose(got[col], ref[col], rtol=1e-12, atol=1e-14 * scale, equal_nan=True,
                                       err_msg=col)
        else:
            assert got[col].tolist() == ref[col].tolist(), col
    assert (got["imag"] != 0).any() and (got["imag"] == 0).any()
