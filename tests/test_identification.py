"""The identification study: the model behind the fit is model.unified; identifiable parameters are recovered
within their intervals at the stated rate over seeds; the unidentifiable cases are flagged."""

import numpy as np
import pandas as pd
import pytest
import scipy.stats

import model
from model.identification import powertrain_fit as ident
from studies import identification as st
from studies import settings


@pytest.fixture(scope="module")
def setup():
    config = settings.merged_config([])
    p = settings.check_config(config)
    return p, dict(config["studies"]["identification"])


@pytest.fixture(scope="module")
def study(setup):
    p, s = setup
    return st.compute(p, s)


@pytest.mark.filterwarnings("ignore::model.ParameterWarning")      # Kt != Kv on purpose
@pytest.mark.parametrize("formulation", ["paper", "thevenin"])
def test_fast_system_is_model_unified(formulation):
    p = model.Parameters.paper().replace(Rs=0.031, Rth=0.017, Cth=7300.0, La=0.0021, Kt=1.1, Kv=0.95, Beq=0.02)
    ref = model.unified(p, formulation, extended=True)
    sys = ident._system(p, formulation)
    assert list(sys.output_labels) == list(ref.output_labels) and list(sys.state_labels) == list(ref.state_labels)
    for a, b in ((sys.A, ref.A), (sys.B, ref.B), (sys.C, ref.C), (sys.D, ref.D)):
        np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-12, atol=1e-12 * np.abs(np.asarray(b)).max())


def test_initial_state_equilibrium_and_free(setup):
    p, s = setup
    u0 = np.array([400.0, 35.0])
    x = ident.initial_state(p, u0, "paper", 0.8)
    A, B = model.unified_matrices(p, "paper")
    rate = A @ x + B @ u0
    np.testing.assert_allclose(rate[:3], 0.0, atol=1e-9)        # Vc, ia, wm at rest; SOC drifts
    assert x[3] == 0.8
    free = ident.initial_state(p, u0, "paper", 0.8, {"Vc0": 390.0, "ia0": 12.0, "wm0": 300.0})
    np.testing.assert_array_equal(free, [390.0, 12.0, 300.0, 0.8])


def test_measurements_are_the_model_plus_noise(setup, study):
    p, s = setup
    _, data, _, sim = study
    # the noise-free signals are model.unified simulated from the equilibrium (an independent path)
    sys = model.unified(p, s["formulation"], extended=True)
    u = data[["Voc_V", "T_load_Nm"]].to_numpy()
    x0, _ = model.equilibrium(sys, u[0], {"SOC": s["SOC0"]})
    ref = model.simulate(sys, data["t_s"].to_numpy(), u, x0)
    for sig, col in st.COLUMNS.items():
        np.testing.assert_allclose(sim[sig], ref[sig], rtol=1e-12, atol=1e-9)
        resid = data[col].to_numpy() - ref[sig]
        # the stated noise level (quantisation adds q^2/12), within the sampling error of the std
        assert abs(resid.std() / s["noise"][col] - 1.0) < 4.0 / np.sqrt(2 * resid.size), col
        q = s["resolution"][col]
        np.testing.assert_allclose(data[col] / q, np.round(data[col] / q), atol=1e-6)
    # the excitation: both square-wave levels, PRBS steps of 2 x amplitude
    T = data["T_load_Nm"].to_numpy()
    levels = {s["T_load_low_Nm"] + k * s["prbs_amplitude_Nm"] for k in (-1, 1)} | \
        {s["T_load_high_Nm"] + k * s["prbs_amplitude_Nm"] for k in (-1, 1)}
    assert set(np.unique(T)) == levels


def test_full_case_recovers_every_parameter(study):
    table = study[0]
    full = table[table["case"] == "full"]
    assert set(full["parameter"]) == set(ident.PARAMETERS) | {"SOC0"}
    assert full["identifiable"].all()
    assert full["covers"].astype(bool).all()
    # relative error below 2 % for all (the record pins them far tighter than the 30 % start offset)
    assert (full["rel_error"].abs() < 0.02).all()
    assert ((full["ci_low"] < full["estimate"]) & (full["estimate"] < full["ci_high"])).all()


def test_no_vterm_flags_rs_and_ra_only(setup, study):
    p, _ = setup
    t = study[0]
    c = t[t["case"] == "no_vterm"].set_index("parameter")
    assert not c.loc["Rs", "identifiable"] and not c.loc["Ra", "identifiable"]
    assert "only a combination" in c.loc["Rs", "reason"] and "Ra" in c.loc["Rs", "reason"]
    assert c.drop(index=["Rs", "Ra"])["identifiable"].all()
    assert c.drop(index=["Rs", "Ra"])["covers"].astype(bool).all()
    # the sum is what the data determine: recovered although each part is off by ~25 %
    total = c.loc["Rs", "estimate"] + c.loc["Ra", "estimate"]
    assert abs(total / (p.battery.Rs + p.drivetrain.Ra) - 1) < 0.01
    assert np.isnan(c.loc["Rs", "ci_low"]) and np.isnan(c.loc["Ra", "ci_high"])
    # the README's sentence about this case names exactly the parameters the case estimates (issue 18: it did not)
    from pathlib import Path

    readme = " ".join((Path(__file__).resolve().parents[1] / "README.md").read_text().split())
    params = dict((case[0], case[2]) for case in st.CASES)["no_vterm"]
    assert f"With only `ia_A` and `wm_rad_s` and `--params {','.join(params)}`" in readme
    assert sorted(c.index) == sorted(params)


def test_short_wm_flags_rth_and_cth(study):
    t = study[0]
    c = t[t["case"] == "short_wm"].set_index("parameter")
    assert not c.loc["Rth", "identifiable"] and not c.loc["Cth", "identifiable"]
    assert c.loc[["Rth", "Cth"], "ci_low"].isna().all() and c.loc[["Rth", "Cth"], "std"].isna().all()
    assert c.loc["Rth", "window_s"] == pytest.approx(10.0)


def test_table_has_no_inf_and_blanks_only_where_flagged(study):
    t = study[0]
    num = t.select_dtypes("number")
    assert not np.isinf(num.to_numpy()).any()
    flagged = ~t["identifiable"].astype(bool)
    for col in ("ci_low", "ci_high", "std"):
        assert (t[col].isna() == flagged).all(), col


def _covers_over_seeds(p, s, seeds, cases, inner=0.5):
    """Per parameter: how many seeds' intervals cover the truth at ``s["level"]``, and at the ``inner`` level.

    The inner interval is the same interval shrunk to ``inner`` (log parameters: ``exp(z +- k q s_z)``, linear
    ones ``theta +- k q std``, ``k = q_inner / q_level`` of the normal distribution: the fits have thousands of
    residuals, so Student's t differs by < 1e-3).  Checking a 95 % interval's coverage alone cannot see one that
    is too wide (at 40 seeds its band is [32, 40]: intervals 3x too wide always pass); at 50 % the band is
    two-sided, [10, 30], and an interval 2x too wide covers ~82 %."""
    counts = inner_counts = None
    k = scipy.stats.norm.ppf(0.5 + inner / 2) / scipy.stats.norm.ppf(0.5 + s["level"] / 2)
    for seed in seeds:
        table = st.run(p, s, seed=seed, cases=cases)[0]
        assert table["identifiable"].all(), (seed, table[~table["identifiable"]][["parameter", "reason"]])
        t = table.set_index("parameter")
        c = t["covers"].astype(bool).astype(int)
        lin = t["kind"] == "nuisance"                      # searched linearly; the physical ones in ln(theta)
        err = np.where(lin, np.abs(t["true"] - t["estimate"]), np.abs(np.log(t["true"] / t["estimate"])))
        half = np.where(lin, t["ci_high"] - t["estimate"], np.log(t["ci_high"] / t["estimate"]))
        ci = pd.Series((err <= k * half).astype(int), index=t.index)
        counts = c if counts is None else counts + c
        inner_counts = ci if inner_counts is None else inner_counts + ci
    return counts, inner_counts


def _band(n, level):
    # two-sided 99.9 % acceptance band of a binomial(n, level) count
    return scipy.stats.binom.ppf([0.0005, 0.9995], n, level)


def _assert_in_band(counts, n, level):
    lo, hi = _band(n, level)
    assert ((counts >= lo) & (counts <= hi)).all(), (level, counts.to_dict(), lo, hi)
    lo_all, hi_all = _band(n * len(counts), level)
    assert lo_all <= int(counts.sum()) <= hi_all, (level, int(counts.sum()), n * len(counts))


@pytest.mark.pipeline          # slow lane: 40 fits, ~6 s
def test_coverage_battery_fast(setup):
    """Battery parameters from Vterm and ia on a shorter, coarser record (60 s at 0.05 s): 40 seeds, fast.
    Coverage at the stated 95 % and at 50 % (the check that the intervals are not too wide)."""
    p, s = setup
    s = dict(s, horizon_s=60.0, dt_s=0.05)
    case = (("battery", ("Vterm", "ia"), ("Rs", "Rth", "Cth"), "equilibrium", False),)
    n = 40
    counts, inner = _covers_over_seeds(p, s, range(1000, 1000 + n), case)
    _assert_in_band(counts, n, s["level"])
    _assert_in_band(inner, n, 0.5)


@pytest.mark.pipeline
def test_coverage_full_case_over_seeds(setup):
    """The full case over 40 seeds: each parameter's count of covers (and the pooled count) within the
    binomial band, at 95 % and at 50 %."""
    p, s = setup
    n = 40
    counts, inner = _covers_over_seeds(p, s, range(n), st.CASES[:1])
    _assert_in_band(counts, n, s["level"])
    _assert_in_band(inner, n, 0.5)


@pytest.mark.pipeline
def test_short_wm_flagged_over_seeds(setup):
    """Rth and Cth from wm over 10 s are flagged for every seed (including those where the local Jacobian alone
    would have reported a confident but wrong Rth: the linearisation rule)."""
    p, s = setup
    for seed in range(12):
        table = st.run(p, s, seed=seed, cases=st.CASES[2:])[0].set_index("parameter")
        assert not table.loc["Rth", "identifiable"] and not table.loc["Cth", "identifiable"], seed


def test_linearisation_rule_catches_a_confident_wrong_rth(setup):
    """Seed 5 of the short_wm case: the local Jacobian alone gives Rth a narrow interval that misses the truth
    (a spurious 20 s time constant fitted in a 10 s window); rule 4 flags it."""
    p, s = setup
    data, _ = st.synthesize(p, s, seed=5)
    t = data["t_s"].to_numpy()
    a, b = np.searchsorted(t, s["short_window_start_s"] - 1e-9), np.searchsorted(t, s["short_window_start_s"]
                                                                                  + s["short_window_s"] + 1e-9)
    d = data.iloc[a:b]
    args = (st.start_parameters(p, ("Rth", "Cth"), s["start_factor"]), d["t_s"].to_numpy(), d["Voc_V"].to_numpy(),
            d["T_load_Nm"].to_numpy(), {"wm": d["wm_rad_s"].to_numpy()}, ("Rth", "Cth"))
    local = ident.fit_powertrain(*args, initial="free", check_linearity=False).fit
    assert local.identifiable[0] and not local.ci_low[0] <= p.battery.Rth <= local.ci_high[0]
    checked = ident.fit_powertrain(*args, initial="free").fit
    assert not checked.identifiable[0] and "nonlinear" in checked.reason[0] and checked.linearity[0] > 2.0


def test_figure_legend_covers_no_data():
    # the legend sat inside the Vterm panel, over the measured data: it must lie outside every panel
    import yaml

    from conftest import PAPER_YAML
    from studies import identification as study

    cfg = yaml.safe_load(PAPER_YAML.read_text())
    p = model.Parameters.from_config(cfg)
    s = dict(study.STUDY.settings(cfg))
    _, data, fits, _ = study.compute(p, s)
    fig = study.figure(data, fits["full"], s)
    fig.canvas.draw()
    assert len(fig.legends) == 1 and not any(ax.get_legend() for ax in fig.axes)
    box = fig.legends[0].get_window_extent()
    assert not any(ax.get_window_extent().overlaps(box) for ax in fig.axes)
    assert not any(ax.title.get_text() and ax.title.get_window_extent().overlaps(box) for ax in fig.axes)
