"""The Monte Carlo tolerance study and the batched analyses behind it (model.analysis.ensemble).

Every batched value is checked against the project's single-system functions (model.bandwidth,
model.core.simulate + step_metrics, the participation-based pair damping ratio, sweep_poles), and the
study's sharding against the unsharded run, bit for bit.
"""

from __future__ import annotations

import copy
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import scipy.stats

import model
from model.analysis import ensemble, transient
from model.analysis.modes import drivetrain_damping_ratio
from model.analysis.sweeps import SWEEP_COLUMNS
from model.core.parameters import PAPER
from studies import monte_carlo as mc
from studies import settings as st


def _table(n: int, seed: int, la_decades=(-0.5, 1.5)) -> pd.DataFrame:
    """Random sets, La over decades so that some have a complex drivetrain pair; Kv = Kt."""
    rng = np.random.default_rng(seed)
    cols = {k: v * rng.uniform(0.7, 1.3, n) for sec in ("battery", "drivetrain") for k, v in PAPER[sec].items()}
    cols["La"] = PAPER["drivetrain"]["La"] * 10 ** rng.uniform(*la_decades, n)
    cols["Kv"] = cols["Kt"]
    return pd.DataFrame(cols)


def _params(df: pd.DataFrame, i: int) -> model.Parameters:
    return model.Parameters.paper().replace(**{k: float(df[k].iat[i]) for k in df.columns})


STEP = dict(T_before=10.0, T_after=60.0, horizon=4.0)


@pytest.fixture(scope="module")
def random_sets():
    df = _table(12, 3)
    return df, {f: ensemble.metrics(df, f, **STEP) for f in model.FORMULATIONS}


@pytest.mark.parametrize("formulation", ["paper", "thevenin"])
def test_batched_bandwidths_equal_model_bandwidth(random_sets, formulation):
    df, m = random_sets
    for i in range(len(df)):
        sys = model.unified(_params(df, i), formulation)
        assert m[formulation]["bw_voc_wm_rad_s"][i] == pytest.approx(model.bandwidth(sys, "Voc", "wm"), rel=1e-9)
        assert m[formulation]["bw_tload_wm_rad_s"][i] == pytest.approx(model.bandwidth(sys, "T_load", "wm"), rel=1e-9)


def test_poles_pair_and_damping_equal_the_single_system_analysis(random_sets):
    df, m = random_sets
    m = m["paper"]
    np.testing.assert_allclose(m["poles"], model.sweep_poles(df), rtol=1e-12, atol=1e-12)
    assert 0 < m["pair_complex"].sum() < len(df)                      # both kinds of pair are covered
    for i in range(len(df)):
        sys = model.unified(_params(df, i))
        assert m["pair_zeta"][i] == pytest.approx(drivetrain_damping_ratio(sys), rel=1e-9)
        b = _params(df, i).battery
        assert m["pole_rc"][i] == pytest.approx(-1 / (b.Rth * b.Cth), rel=0.05)   # the RC mode, shifted a little


@pytest.mark.parametrize("formulation", ["paper", "thevenin"])
def test_step_extremes_equal_a_fine_simulation(random_sets, formulation):
    """Peak current, sag and speed drop against model.core.simulate at dt = 1e-5 s and step_metrics.
    (The DC values agree to ~1e-8 only: A's entries span eight decades, 1/Cth ~ 1e-4 against
    1/La ~ 1e3, and the two equilibrium solves round differently.)"""
    df, m = random_sets
    m = m[formulation]
    for i in range(0, len(df), 2):
        p = _params(df, i)
        sys = model.unified(p, formulation, extended=True)
        t = model.time_grid(1.0 + STEP["horizon"], 1e-5, [1.0])
        x0, _ = model.equilibrium(sys, np.array([p.battery.Voc, STEP["T_before"]]), {"SOC": 1.0})
        sim = model.simulate(sys, t, model.step_inputs(t, p.battery.Voc, STEP["T_before"], STEP["T_after"], 1.0), x0)
        ref = transient.step_metrics(sim, 1.0)
        assert m["initial_current_A"][i] == pytest.approx(ref["initial_current_A"], rel=1e-7)
        assert m["peak_current_A"][i] == pytest.approx(ref["peak_current_A"], rel=1e-7)
        assert m["final_current_A"][i] == pytest.approx(ref["final_current_A"], rel=1e-7)
        assert m["vterm_before_V"][i] == pytest.approx(ref["vterm_before_V"], rel=1e-7)
        assert m["vterm_sag_V"][i] == pytest.approx(ref["vterm_sag_V"], rel=1e-6)
        assert m["speed_drop_rad_s"][i] == pytest.approx(ref["speed_drop_rad_s"], rel=1e-7)


def test_nearly_double_poles_path_agrees_with_the_residues(monkeypatch):
    """The matrix-exponential path (used where two poles nearly coincide) on every set: the same
    end values, and extremes within the resolution of its finer grid (it does not refine)."""
    df = _table(6, 5)
    fast = ensemble.metrics(df, **STEP)
    monkeypatch.setattr(ensemble, "NEAR_DOUBLE", np.inf)
    slow = ensemble.metrics(df, **STEP)
    for k in ("final_current_A", "speed_drop_rad_s"):
        np.testing.assert_allclose(slow[k], fast[k], rtol=1e-9)
    for k in ("peak_current_A", "vterm_sag_V"):
        np.testing.assert_allclose(slow[k], fast[k], rtol=1e-4)
        assert np.all(np.abs(slow[k]) <= np.abs(fast[k]) * (1 + 1e-12))    # the refined extreme is never smaller


def test_a_critically_damped_pair_is_routed_to_the_exact_path():
    """A set tuned to a double drivetrain pole (bisection on La): finite, and equal to a simulation."""
    base = model.Parameters.paper()
    lo, hi = 1e-4, 1.0                                   # La giving a real pair, a complex pair
    for _ in range(200):
        mid = np.sqrt(lo * hi)
        lam = model.sweep_poles(pd.DataFrame({"La": [mid]}))[0]
        lo, hi = (mid, hi) if not np.any(lam.imag) else (lo, mid)
    df = pd.DataFrame({"La": [lo]})
    lam = model.sweep_poles(df)[0]
    pair = lam[np.argsort(np.abs(lam))][2:]
    assert abs(pair[0] - pair[1]) / abs(pair[0]) < ensemble.NEAR_DOUBLE
    m = ensemble.metrics(df, **STEP)
    p = base.replace(La=lo)
    sys = model.unified(p, extended=True)
    t = model.time_grid(1.0 + STEP["horizon"], 1e-5, [1.0])
    x0, _ = model.equilibrium(sys, np.array([p.battery.Voc, STEP["T_before"]]), {"SOC": 1.0})
    ref = transient.step_metrics(model.simulate(sys, t, model.step_inputs(t, p.battery.Voc, STEP["T_before"],
                                                                            STEP["T_after"], 1.0), x0), 1.0)
    assert np.isfinite(m["peak_current_A"][0])
    assert m["peak_current_A"][0] == pytest.approx(ref["peak_current_A"], rel=1e-4)
    assert m["vterm_sag_V"][0] == pytest.approx(ref["vterm_sag_V"], rel=1e-4)
    assert m["pair_zeta"][0] == pytest.approx(1.0, abs=1e-3)


# ------------------------------------------------------------------------------ the study
def _config(**mc_settings) -> dict:
    config = st.merged_config([])
    config["studies"]["monte_carlo"].update(mc_settings)
    st.check_config(config)
    return config


def test_draws_are_fixed_per_block_and_kt_kv_move_together():
    config = _config(samples=3000, tolerance=0.2)
    p = model.Parameters.from_config(config)
    s = config["studies"]["monte_carlo"]
    b1 = mc.draw_block(p, s, 1)
    assert len(b1) == mc.BLOCK and len(mc.draw_block(p, s, 2)) == 3000 - 2 * mc.BLOCK
    np.testing.assert_array_equal(b1["Kv"] / b1["Kt"], p.drivetrain.Kv / p.drivetrain.Kt)
    for k in SWEEP_COLUMNS:                               # within +/- 20 % of nominal
        nominal = getattr(p.battery if k in ("Voc", "Rs", "Rth", "Cth", "Qnom_Ah") else p.drivetrain, k)
        assert np.all(np.abs(b1[k] / nominal - 1) <= 0.2 + 1e-15), k
    # one tolerance changed: every other parameter's draw is the same; a listed mapping varies only its keys
    only = mc.draw_block(p, dict(s, tolerance={"Rs": 0.5}), 1)
    assert not np.allclose(only["Rs"], b1["Rs"]) and np.all(np.abs(only["Rs"] / p.battery.Rs - 1) <= 0.5)
    np.testing.assert_array_equal(only["Cth"], p.battery.Cth)
    np.testing.assert_allclose((only["Rs"] / p.battery.Rs - 1) / 0.5, (b1["Rs"] / p.battery.Rs - 1) / 0.2,
                               rtol=1e-9, atol=1e-14)    # the same uniform draw, scaled


@pytest.mark.parametrize("shards", [3])   # uneven: 6 blocks in 2 + 2 + 2, the last one short (Snakemake: 1 vs 4)
def test_sharded_equals_unsharded_bit_for_bit(tmp_path, shards):
    """Each shard saved to a file and merged, as the pipeline does: the same bytes as one shard."""
    base = _config(samples=5 * mc.BLOCK + 17, shards=1, samples_table_max=2000, sensitivity_max=3000)
    split = copy.deepcopy(base)
    split["studies"]["monte_carlo"]["shards"] = shards
    outs = {}
    for name, config in (("one", base), ("split", split)):
        n = config["studies"]["monte_carlo"]["shards"]
        paths = [str(tmp_path / name / "shards" / f"{i}.npy") for i in range(n)]
        for i, path in enumerate(paths):
            mc.run_shard(config, i, n, path)
        root = tmp_path / name / "results"
        outs[name] = {k: str(root / o.path) for k, o in mc.STUDY.outputs.items()}
        mc.STUDY.main(config, outs[name], shards=paths)
    for key in outs["one"]:
        assert Path(outs["one"][key]).read_bytes() == Path(outs["split"][key]).read_bytes(), key
    assert len(pd.read_csv(outs["one"]["samples"])) == 2000          # the first samples_table_max samples
    # the statistics use every sample, the table only the first ones: the in-process run agrees
    summ, _, _ = mc.compute(model.Parameters.from_config(base), mc.STUDY.settings(base))
    written = pd.read_csv(outs["one"]["table"])
    assert int(written["samples"].iloc[0]) == 5 * mc.BLOCK + 17
    np.testing.assert_allclose(written["mean"].to_numpy(float), summ["mean"].to_numpy(float), rtol=1e-14)


def test_the_summary_and_probabilities_follow_from_the_samples(tmp_path):
    config = _config(samples=4 * mc.BLOCK, shards=1, current_limit_A=55.0)
    p = model.Parameters.from_config(config)
    summ, table, sens = mc.compute(p, mc.STUDY.settings(config))
    assert len(table) == 4 * mc.BLOCK and list(table["sample"]) == list(range(4 * mc.BLOCK))
    dist = summ[summ["kind"] == "distribution"].set_index("quantity")
    peak = table["peak_current_A"]
    assert dist.loc["peak_current_A", "p50"] == pytest.approx(float(np.median(peak)), rel=1e-12)
    assert dist.loc["peak_current_A", "max"] == pytest.approx(float(peak.max()), rel=1e-15)
    prob = summ[summ["kind"] == "probability"].set_index("quantity")
    row = prob.loc["P(peak current > 55 A)"]
    assert row["count"] == int((peak > 55.0).sum()) and 0 < row["probability"] < 1
    assert row["ci_low"] < row["probability"] < row["ci_high"]
    # the nominal column is the paper's set itself
    nominal = ensemble.metrics(pd.DataFrame({"Rs": [p.battery.Rs]}), T_before=0.0, T_after=50.0, horizon=4.0)
    assert dist.loc["peak_current_A", "nominal"] == pytest.approx(float(nominal["peak_current_A"][0]), rel=1e-12)
    # physics of the ranking: I = T / Kt moves the current, Rth Cth the electrochemical pole
    top = sens[sens["rank"] == 1].set_index("quantity")
    assert top.loc["peak_current_A", "parameter"] == "Kt (with Kv)" and top.loc["peak_current_A", "spearman_rho"] < -0.9
    assert set(sens[(sens["quantity"] == "pole_rc") & (sens["rank"] <= 2)]["parameter"]) == {"Rth", "Cth"}
    assert "pole_pair_1_im" not in set(sens["quantity"])                # never varies here: no ranking


def test_wilson_interval_known_values():
    lo, hi = mc._wilson(0, 100)
    assert lo == pytest.approx(0.0, abs=1e-15) and hi == pytest.approx(0.036994, abs=1e-6)
    lo, hi = mc._wilson(50, 100)
    assert (lo, hi) == (pytest.approx(0.403832, abs=1e-6), pytest.approx(0.596168, abs=1e-6))
    assert all(np.isnan(mc._wilson(0, 0)))


@pytest.mark.parametrize("k,n", [(0, 1), (1, 1), (3, 7), (0, 4096), (17, 4096), (4095, 4096), (2048, 4096)])
def test_wilson_interval_is_the_score_formula(k, n):
    """The library's interval (scipy.stats.binomtest) against Wilson's closed form written out here."""
    z = scipy.stats.norm.ppf(0.975)
    ph = k / n
    mid = (ph + z * z / (2 * n)) / (1 + z * z / n)
    half = z * np.sqrt(ph * (1 - ph) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    lo, hi = mc._wilson(k, n)
    assert lo == pytest.approx(max(0.0, mid - half), abs=1e-14) and hi == pytest.approx(min(1.0, mid + half), abs=1e-14)
    lo90, hi90 = mc._wilson(k, n, level=0.90)
    assert lo90 >= lo and hi90 <= hi                      # a lower level gives a nested, narrower interval


@pytest.mark.parametrize("change,key", [
    ({"shards": 9, "samples": 4096}, "studies.monte_carlo.shards"),
    ({"tolerance": 1.0}, "studies.monte_carlo.tolerance"),
    ({"tolerance": {"Kv": 0.1}}, "studies.monte_carlo.tolerance"),
    ({"samples": 0}, "studies.monte_carlo.samples"),
    ({"current_limit_A": -5}, "studies.monte_carlo.current_limit_A"),
])
def test_bad_settings_are_refused_naming_the_key(change, key):
    config = st.merged_config([])
    config["studies"]["monte_carlo"].update(change)
    with pytest.raises(st.ConfigError) as err:
        st.check_config(config)
    assert key in str(err.value)


def test_stale_shards_are_refused(tmp_path):
    config = _config(samples=2 * mc.BLOCK, shards=2)
    path = str(tmp_path / "0.npy")
    mc.run_shard(config, 0, 2, path)
    with pytest.raises(ValueError, match="stale shard files"):
        mc.STUDY.main(config, {k: str(tmp_path / o.path) for k, o in mc.STUDY.outputs.items()}, shards=[path])
    with pytest.raises(ValueError, match="shard count"):
        mc.run_shard(config, 0, 3, path)


def test_histogram_title_names_a_subset_only_when_there_is_one():
    # a title "16384 samples (histograms of the first 16384)" said nothing; with fewer rows it must say so
    rng = np.random.default_rng(0)
    samples = pd.DataFrame({k: rng.normal(1.0, 0.1, 50) for k in mc.HIST})
    summary = pd.DataFrame({"quantity": mc.HIST, "nominal": 1.0, "p05": 0.9, "p95": 1.1})
    settings = {"monte_carlo": {"current_limit_A": 1.0}}
    for total, want in ((50, "50 samples (histograms of all of them)"), (400, "400 samples (histograms of the first 50)")):
        fig = mc.figure(samples, summary.assign(samples=total), settings)
        assert fig._suptitle.get_text() == f"Monte Carlo tolerances: {want}"
