"""Tests of model.analysis.modes and model.analysis.frequency: mode table definitions and labels, DC gains against
the hand-solved DC circuit, bandwidth against closed forms and brute force, and the relation
between the paper's and the Thevenin formulation's Voc -> wm transfer functions.
"""

from __future__ import annotations

import control as ct
import numpy as np
import pytest

import model
from conftest import fig3_matrices
from model.analysis import frequency

# ------------------------------------------------------------------------------ helpers


def _hand(p):
    b, d = p.battery, p.drivetrain
    return dict(Voc=b.Voc, Rs=b.Rs, Rth=b.Rth, Cth=b.Cth, Ra=d.Ra, La=d.La, Kt=d.Kt, Kv=d.Kv,
                Jeq=d.Jeq, Beq=d.Beq)


def _three_state(p, formulation):
    """[Vc, ia, wm] model without SOC: the hand-written oracle (tests/conftest.py) without its SOC row and column."""
    A, B = fig3_matrices(p, formulation)
    return A[:3, :3], B[:3, 0], B[:3, 1]


def _mag(A, b, c, omega):
    """|c (jw I - A)^-1 b| on a grid, batched."""
    M = 1j * omega[:, None, None] * np.eye(A.shape[0]) - A
    x = np.linalg.solve(M, np.broadcast_to(b, (omega.size, b.size))[..., None])[..., 0]
    return np.abs(x @ c)


def _brute_force_bandwidth(A, b, c, g0, lo, hi, n=150_000):
    """First w where |G| drops to |g0|/sqrt(2): dense log grid, then linear interpolation in log-log."""
    w = np.logspace(np.log10(lo), np.log10(hi), n)
    m = _mag(A, b, c, w)
    target = abs(g0) / np.sqrt(2)
    assert m[0] > target
    k = int(np.nonzero(m < target)[0][0])
    lw, lm = np.log(w[k - 1:k + 1]), np.log(m[k - 1:k + 1])
    return float(np.exp(lw[0] + (np.log(target) - lm[0]) * (lw[1] - lw[0]) / (lm[1] - lm[0])))


def _dc_by_hand(p, formulation):
    """DC gains of every channel from the DC circuit: capacitor open, inductor shorted.

    R_total = Ra + Rs + Rth, D = Kt Kv + R_total Beq,
    wm = (Kt Voc - R_total T)/D, ia = (Beq wm + T)/Kt.
    """
    h = _hand(p)
    Rt = h["Ra"] + h["Rs"] + h["Rth"]
    D = h["Kt"] * h["Kv"] + Rt * h["Beq"]
    g = {("Voc", "wm"): h["Kt"] / D, ("T_load", "wm"): -Rt / D,
         ("Voc", "ia"): h["Beq"] / D, ("T_load", "ia"): h["Kv"] / D}
    for u in ("Voc", "T_load"):
        one = 1.0 if u == "Voc" else 0.0
        ia = g[(u, "ia")]
        g[(u, "Vc")] = one - h["Rth"] * ia if formulation == "paper" else h["Rth"] * ia
        g[(u, "Vterm")] = one - (h["Rth"] + h["Rs"]) * ia
        g[(u, "Te")] = h["Kt"] * ia
    return g


# ---------------------------------------------------------------------------------- modes
@pytest.mark.parametrize("formulation", ["paper", "thevenin"])
def test_mode_labels_follow_the_papers_time_scales(paper_params, formulation):
    df = model.modes(model.unified(paper_params, formulation))
    assert list(df["mode"]) == ["electrical", "electromechanical", "electrochemical", "energy (SOC)"]
    assert list(df["dominant_state"]) == ["ia", "wm", "Vc", "SOC"]
    np.testing.assert_allclose(df["real"], [-81.8535, -8.1532, -0.0050, 0.0], atol=5e-5)
    np.testing.assert_array_equal(df["imag"], 0.0)


@pytest.mark.parametrize("which", ["paper", "thevenin", "drivetrain"])
def test_mode_table_definitions(paper_params, which):
    sys = model.drivetrain_only(paper_params) if which == "drivetrain" else model.unified(paper_params, which)
    df = model.modes(sys)
    lam = df["real"].to_numpy() + 1j * df["imag"].to_numpy()
    np.testing.assert_allclose(np.sort_complex(lam), np.sort_complex(np.linalg.eigvals(sys.A)), atol=1e-12)
    live = np.abs(lam) > 0
    np.testing.assert_allclose(df["natural_freq_rad_s"], np.abs(lam), rtol=1e-14)
    np.testing.assert_allclose(df["damping_ratio"][live], -lam.real[live] / np.abs(lam[live]), rtol=1e-14)
    np.testing.assert_allclose(df["time_constant_s"][live], -1 / lam.real[live], rtol=1e-14)
    assert np.all(np.diff(df["real"]) >= 0)  # fastest first
    numeric = df.select_dtypes("number").to_numpy()
    assert not np.any(np.isinf(numeric))


def test_origin_pole_has_blank_time_constant_and_damping(paper_params):
    df = model.modes(model.unified(paper_params, "paper"))
    soc = df[df["mode"] == "energy (SOC)"].iloc[0]
    assert soc["real"] == 0.0 and soc["natural_freq_rad_s"] == 0.0
    assert np.isnan(soc["time_constant_s"]) and np.isnan(soc["damping_ratio"])
    row = df.to_csv(index=False).strip().splitlines()[-1].split(",")
    cols = list(df.columns)
    assert row[cols.index("time_constant_s")] == "" and row[cols.index("damping_ratio")] == ""
    assert "inf" not in df.to_csv(index=False)


def test_real_poles_have_unit_damping_and_the_papers_time_constants(paper_params):
    df = model.modes(model.unified(paper_params, "paper"))
    np.testing.assert_array_equal(df["damping_ratio"][:3], 1.0)
    np.testing.assert_allclose(df["time_constant_s"][:3], [1 / 81.8535, 1 / 8.1532, 200.0], rtol=2e-3)


def test_drivetrain_pair_damping_and_natural_frequency_by_hand(paper_params):
    h = _hand(paper_params)
    wn = np.sqrt((h["Ra"] * h["Beq"] + h["Kt"] * h["Kv"]) / (h["La"] * h["Jeq"]))
    zeta = (h["Ra"] / h["La"] + h["Beq"] / h["Jeq"]) / (2 * wn)
    df = model.modes(model.drivetrain_only(paper_params))
    assert list(df["mode"]) == ["electromechanical"] * 2
    np.testing.assert_allclose(df["natural_freq_rad_s"], wn, rtol=1e-13)
    np.testing.assert_allclose(df["damping_ratio"], zeta, rtol=1e-13)
    assert df["imag"][0] == pytest.approx(6.4679, abs=5e-5) and df["imag"][1] == -df["imag"][0]
    assert zeta == pytest.approx(0.9681, abs=5e-5)  # underdamped, but barely


@pytest.mark.parametrize("formulation", ["paper", "thevenin"])
def test_participation_factors_sum_to_one_and_match_an_independent_computation(paper_params, formulation):
    sys = model.unified(paper_params, formulation)
    df = model.modes(sys)
    cols = [f"participation_{s}" for s in model.STATES]
    P = df[cols].to_numpy()
    np.testing.assert_allclose(P.sum(axis=1), 1.0, rtol=1e-13)
    assert np.all(P >= 0)
    # independent: right eigenvectors V, left ones as rows of inv(V)
    lam, V = np.linalg.eig(np.asarray(sys.A))
    W = np.linalg.inv(V)
    ref = np.abs(V * W.T)
    ref = ref / ref.sum(axis=0)
    for i, l in enumerate(lam):
        j = int(np.argmin(np.abs(df["real"] + 1j * df["imag"] - l)))
        np.testing.assert_allclose(P[j], ref[:, i], atol=1e-9)
    # SOC participates only in its own mode: its left eigenvector component is 0 elsewhere
    np.testing.assert_array_equal(df["participation_SOC"], [0, 0, 0, 1])
    assert list(df["dominant_state"]) == [model.STATES[k] for k in P.argmax(axis=1)]


# ------------------------------------------------------------------------------ DC gain
@pytest.mark.parametrize("formulation", ["paper", "thevenin"])
@pytest.mark.parametrize("changes", [{}, {"Kt": 1.2, "Kv": 0.8, "Beq": 0.3, "Rth": 0.1}])
def test_dc_gain_equals_the_hand_dc_solution(paper_params, formulation, changes):
    p = paper_params.replace(**changes)
    sys = model.unified(p, formulation, extended=True)
    for (u, y), g in _dc_by_hand(p, formulation).items():
        assert model.dc_gain(sys, u, y) == pytest.approx(g, rel=1e-10, abs=1e-15), (u, y)


def test_dc_gain_of_the_paper_numbers(paper_params):
    sys = model.unified(paper_params, "paper")
    # Kt/(Kt Kv + 0.11 * 0.01) and -0.11/(1 + 0.0011)
    assert model.dc_gain(sys, "Voc", "wm") == pytest.approx(1 / 1.0011, rel=1e-13)
    assert model.dc_gain(sys, "T_load", "wm") == pytest.approx(-0.11 / 1.0011, rel=1e-13)
    dt = model.drivetrain_only(paper_params)
    assert model.dc_gain(dt, "Voc", "wm") == pytest.approx(1 / (1 + 0.05 * 0.01), rel=1e-13)


@pytest.mark.parametrize("formulation", ["paper", "thevenin"])
@pytest.mark.parametrize("u", ["Voc", "T_load"])
def test_soc_output_has_no_dc_gain(paper_params, formulation, u):
    sys = model.unified(paper_params, formulation)
    with pytest.raises(ValueError, match="integrator"):
        model.dc_gain(sys, u, "SOC")
    with pytest.raises(ValueError):
        model.bandwidth(sys, u, "SOC")


def test_minimal_channel_removes_soc_only_where_it_is_hidden(paper_params):
    sys = model.unified(paper_params, "paper")
    A3, b3, c3, d3 = frequency.minimal_channel(sys, "Voc", "wm")
    np.testing.assert_array_equal(A3, np.asarray(sys.A)[:3, :3])
    np.testing.assert_array_equal(c3, [[0, 0, 1]])
    A4 = frequency.minimal_channel(sys, "Voc", "SOC")[0]
    assert A4.shape == (4, 4)


def test_unknown_channel_names_are_rejected(paper_params):
    sys = model.unified(paper_params)
    with pytest.raises(ValueError, match="input"):
        model.dc_gain(sys, "Va", "wm")
    with pytest.raises(ValueError, match="output"):
        model.bandwidth(sys, "Voc", "speed")


# ----------------------------------------------------------------------------- bandwidth
@pytest.mark.parametrize("formulation", ["paper", "thevenin"])
def test_python_control_bandwidth_is_fooled_by_the_soc_integrator(paper_params, formulation):
    """The pitfall model.bandwidth exists for: python-control 0.10's dcgain() of any channel of the
    4-state model is nan (A is singular), and bandwidth() then returns inf (or nan) silently."""
    sys = model.unified(paper_params, formulation)
    g = sys.ct["wm", "Voc"]
    with np.errstate(all="ignore"):
        assert np.isnan(ct.dcgain(g))
        bw = ct.bandwidth(g)
    assert np.isinf(bw) or np.isnan(bw)
    ours = model.bandwidth(sys, "Voc", "wm")
    assert np.isfinite(ours) and ours > 0


def test_drivetrain_bandwidth_closed_form(paper_params):
    """G(s) = Kt/((La s + Ra)(Jeq s + Beq) + Kt Kv).  With x = w^2 and c0 = Ra Beq + Kt Kv,
    |den(jw)|^2 = (c0 - La Jeq x)^2 + (Ra Jeq + La Beq)^2 x = 2 c0^2 is the quadratic
    (La Jeq)^2 x^2 + ((Ra Jeq + La Beq)^2 - 2 c0 La Jeq) x - c0^2 = 0 (one positive root)."""
    for changes in ({}, {"Ra": 0.005, "Beq": 0.0}, {"La": 0.01, "Jeq": 0.2, "Kt": 0.5, "Kv": 0.5}):
        p = paper_params.replace(**changes)
        h = _hand(p)
        c0 = h["Ra"] * h["Beq"] + h["Kt"] * h["Kv"]
        qa = (h["La"] * h["Jeq"]) ** 2
        qb = (h["Ra"] * h["Jeq"] + h["La"] * h["Beq"]) ** 2 - 2 * c0 * h["La"] * h["Jeq"]
        x = (-qb + np.sqrt(qb ** 2 + 4 * qa * c0 ** 2)) / (2 * qa)
        sys = model.drivetrain_only(p)
        exact_3db = -10 * np.log10(2.0)  # |G(0)|/sqrt(2) exactly
        assert model.bandwidth(sys, "Voc", "wm", drop_db=exact_3db) == pytest.approx(np.sqrt(x), rel=1e-10)
        # the default level is |G(0)|/sqrt(2) exactly (model.analysis.frequency.BANDWIDTH_LEVEL)
        assert model.bandwidth(sys, "Voc", "wm") == pytest.approx(np.sqrt(x), rel=1e-10)
        assert model.analysis.frequency.BANDWIDTH_DB == pytest.approx(exact_3db, rel=1e-15)
    assert model.bandwidth(model.drivetrain_only(paper_params), "Voc", "wm") == pytest.approx(17.4001, abs=1e-4)


@pytest.mark.parametrize("formulation,u", [("thevenin", "Voc"), ("thevenin", "T_load"),
                                           ("paper", "Voc"), ("paper", "T_load")])
def test_unified_bandwidth_against_brute_force(paper_params, formulation, u):
    A, b_voc, b_tl = _three_state(paper_params, formulation)
    g0 = _dc_by_hand(paper_params, formulation)[(u, "wm")]
    ref = _brute_force_bandwidth(A, b_voc if u == "Voc" else b_tl, np.array([0, 0, 1.0]), g0, 1e-6, 1e4)
    got = model.bandwidth(model.unified(paper_params, formulation), u, "wm")
    assert got == pytest.approx(ref, rel=1e-6)


def test_paper_voc_bandwidth_is_the_rc_corner_thevenin_is_electromechanical(paper_params):
    a = 1 / (paper_params.battery.Rth * paper_params.battery.Cth)
    bw_paper = model.bandwidth(model.unified(paper_params, "paper"), "Voc", "wm")
    bw_thev = model.bandwidth(model.unified(paper_params, "thevenin"), "Voc", "wm")
    assert bw_paper == pytest.approx(a, rel=1e-3)       # 0.005 rad/s: the RC low-pass
    assert 5.0 < bw_thev < 10.0                          # near the 8.15 rad/s mode
    assert bw_thev / bw_paper > 1000


def test_bandwidth_of_a_channel_that_never_drops_is_nan(paper_params):
    # Voc -> Vterm (Thevenin, Rs = 0): Vterm = Voc - Vc with |Vc| <= Rth |ia| tiny, so |G| stays ~ 1
    sys = model.unified(paper_params.replace(Rs=0.0), "thevenin", extended=True)
    w = np.logspace(-8, 8, 4001)
    assert model.frequency_response(sys, "Voc", "Vterm", w)["magnitude"].min() > 0.999
    assert np.isnan(model.bandwidth(sys, "Voc", "Vterm"))
    # with the paper's Rs = 0.04 the terminal sags near the electromechanical modes and it does drop
    bw = model.bandwidth(model.unified(paper_params, "thevenin", extended=True), "Voc", "Vterm")
    assert 1.0 < bw < 100.0


# ------------------------------------------------------------------ frequency response
OMEGAS = np.array([1e-4, 1e-3, 5e-3, 2e-2, 0.1, 1.0, 8.0, 30.0, 100.0, 1e3])


def test_paper_voc_to_wm_is_the_thevenin_one_through_the_rc_low_pass(paper_params):
    """G_paper(s) = a/(s + a) G_thevenin(s), a = 1/(Rth Cth): the paper feeds Voc to the capacitor."""
    a = 1 / (paper_params.battery.Rth * paper_params.battery.Cth)
    s = 1j * OMEGAS
    gp = frequency.evaluate(frequency.minimal_channel(model.unified(paper_params, "paper"), "Voc", "wm"), s)
    gt = frequency.evaluate(frequency.minimal_channel(model.unified(paper_params, "thevenin"), "Voc", "wm"), s)
    np.testing.assert_allclose(gp, a / (s + a) * gt, rtol=1e-9)
    # and the T_load channel is the same in both (the same circuit)
    tp = frequency.evaluate(frequency.minimal_channel(model.unified(paper_params, "paper"), "T_load", "wm"), s)
    tt = frequency.evaluate(frequency.minimal_channel(model.unified(paper_params, "thevenin"), "T_load", "wm"), s)
    np.testing.assert_allclose(tp, tt, rtol=1e-9)
    # via frequency_response: magnitude ratio and phase difference of the first-order lag
    fp = model.frequency_response(model.unified(paper_params, "paper"), "Voc", "wm", OMEGAS)
    ft = model.frequency_response(model.unified(paper_params, "thevenin"), "Voc", "wm", OMEGAS)
    np.testing.assert_allclose(fp["magnitude"] / ft["magnitude"], a / np.sqrt(OMEGAS ** 2 + a ** 2), rtol=1e-9)
    np.testing.assert_allclose(fp["phase_deg"] - ft["phase_deg"], -np.degrees(np.arctan(OMEGAS / a)), atol=1e-7)


def test_frequency_response_matches_the_drivetrain_closed_form(paper_params):
    h = _hand(paper_params)
    s = 1j * OMEGAS
    g = h["Kt"] / ((h["La"] * s + h["Ra"]) * (h["Jeq"] * s + h["Beq"]) + h["Kt"] * h["Kv"])
    fr = model.frequency_response(model.drivetrain_only(paper_params), "Voc", "wm", OMEGAS)
    np.testing.assert_allclose(fr["omega_rad_s"], OMEGAS)
    np.testing.assert_allclose(fr["magnitude"], np.abs(g), rtol=1e-12)
    np.testing.assert_allclose(fr["magnitude_db"], 20 * np.log10(np.abs(g)), rtol=1e-12)
    np.testing.assert_allclose(fr["phase_deg"], np.degrees(np.unwrap(np.angle(g))), atol=1e-9)


@pytest.mark.parametrize("formulation", ["paper", "thevenin"])
def test_frequency_response_matches_python_control_away_from_dc(paper_params, formulation):
    sys = model.unified(paper_params, formulation)
    for u in model.INPUTS:
        for y in model.STATES:
            fr = model.frequency_response(sys, u, y, OMEGAS)
            ref = np.array([sys.ct(1j * w)[model.STATES.index(y), model.INPUTS.index(u)] for w in OMEGAS])
            np.testing.assert_allclose(fr["magnitude"], np.abs(ref), rtol=1e-9, atol=1e-300)


def test_soc_channel_rolls_off_as_an_integrator(paper_params):
    # Voc -> SOC, thevenin, far above every pole but the origin's: ... |G| ~ 1/(Qnom w) * |G_ia|
    sys = model.unified(paper_params, "thevenin")
    w = np.array([1e-3, 1e-2])
    fr_soc = model.frequency_response(sys, "Voc", "SOC", w)
    fr_ia = model.frequency_response(sys, "Voc", "ia", w)
    np.testing.assert_allclose(fr_soc["magnitude"], fr_ia["magnitude"] / (paper_params.battery.Qnom * w), rtol=1e-12)


def test_frequency_response_at_dc_equals_the_dc_gain(paper_params):
    sys = model.unified(paper_params, "paper")
    fr = model.frequency_response(sys, "Voc", "wm", np.array([0.0, 1.0]))
    assert fr["magnitude"][0] == pytest.approx(abs(model.dc_gain(sys, "Voc", "wm")), rel=1e-12)


# ------------------------------------------------------------------------------ batched pole sweep
def _random_table(n, seed=3):
    import pandas as pd

    rng = np.random.default_rng(seed)
    cols = {k: v * rng.uniform(0.3, 1.7, n) for sec in ("battery", "drivetrain")
            for k, v in model.core.parameters.PAPER[sec].items()}
    cols["La"] = 1e-3 * 10 ** rng.uniform(-1.0, 1.5, n)      # both real and complex drivetrain pairs
    cols["Kv"] = cols["Kt"]
    return pd.DataFrame(cols)


def test_sweep_poles_equals_lapack_on_every_set(paper_params):
    df = _random_table(400)
    got = model.sweep_poles(df)
    assert got.shape == (400, 4)
    n_complex = 0
    for i in range(len(df)):
        q = paper_params.replace(**{k: float(df[k].iat[i]) for k in df.columns})
        lam = np.linalg.eigvals(fig3_matrices(q, "paper")[0])           # the hand-written oracle
        lam = lam[np.lexsort((lam.imag, lam.real))]
        np.testing.assert_allclose(got[i], lam, rtol=1e-9, atol=1e-12 * np.abs(lam).max())
        n_complex += bool(np.any(lam.imag != 0))
    assert 0 < n_complex < len(df)                   # the sample covers both cases
    # each row sorted by real part, then imaginary part; the SOC pole exactly 0; pairs exact conjugates
    assert np.all(np.diff(got.real, axis=1) >= 0)
    assert np.all(got[:, -1] == 0) or np.all(np.any(got == 0, axis=1))
    pairs = np.abs(got.imag) > 0
    assert np.all(pairs.sum(axis=1) % 2 == 0)
    np.testing.assert_array_equal(np.sort(got.imag[pairs]), np.sort(-got.imag[pairs]))


def test_sweep_poles_defaults_formulations_and_validation(paper_params):
    import pandas as pd

    # a missing column takes the paper's value: one row with Rs only is the paper's pole set
    lam = np.sort_complex(model.unified(paper_params).poles())
    np.testing.assert_allclose(model.sweep_poles(pd.DataFrame({"Rs": [0.04]}))[0], np.sort(lam.real), rtol=1e-12)
    df = _random_table(50)
    np.testing.assert_allclose(model.sweep_poles(df, "thevenin"), model.sweep_poles(df, "paper"), rtol=1e-11,
                               atol=1e-12)
    with pytest.raises(model.ParameterError, match=r"battery.Cth \(row 2\) = -1.0: must be > 0"):
        model.sweep_poles(pd.DataFrame({"Cth": [1.0, 2.0, -1.0]}))
    with pytest.raises(model.ParameterError, match="did you mean 'Cth'"):
        model.sweep_poles(pd.DataFrame({"Cht": [1.0]}))


def test_batched_poles_handles_other_sizes_and_a_triple_root():
    A = np.array([[[-2.0, 1.0, 0.0], [0.0, -2.0, 1.0], [0.0, 0.0, -2.0]]])     # a triple root (Jordan)
    np.testing.assert_allclose(model.batched_poles(A)[0], [-2, -2, -2], atol=1e-4)   # ~eps^(1/3): ill-conditioned
    B = np.diag([-1.0, -3.0])[None]
    np.testing.assert_array_equal(model.batched_poles(B)[0], [-3, -1])



def test_dc_gain_of_a_stiff_but_regular_closed_loop_is_finite():
    """The extreme-parameter run (La = 1 uH, Cth = 1e7 F) of the control study: its closed loop has
    singular values from 7e9 down to 4e-6 (a 5e-6 1/s RC pole beside a 5e5 1/s current loop), below
    matrix_rank's tolerance unbalanced, so dc_gain called the slow pole an integrator.  Balanced, it
    is regular; the PI's integral action makes the load -> speed gain 0 (to rounding, against the
    open plant's -0.11 rad/s per N m), and SOC's integrator is still found."""
    import scipy.linalg

    from model import control as mc
    from model.analysis.frequency import dc_gain, minimal_channel

    p = model.Parameters.paper().replace(Cth=1e7, Qnom_Ah=1e5, La=1e-6)
    s = mc.with_defaults({})
    a = mc.analyse(p, mc.design("pi", p, "drivetrain_only", "nominal", 300.0, 50.0, "thevenin", s), "unified",
                   300.0, 50.0)
    A = minimal_channel(a.linear, "T_load", "wm")[0]
    assert np.linalg.matrix_rank(A) < A.shape[0]                       # what the unbalanced test saw
    assert np.linalg.matrix_rank(scipy.linalg.matrix_balance(A, permute=False)[0]) == A.shape[0]
    assert abs(dc_gain(a.linear, "T_load", "wm")) < 1e-9
    assert dc_gain(model.unified(p), "T_load", "wm") < -1e-3          # the open plant has a speed droop
    with pytest.raises(ValueError, match="keeps an integrator"):
        dc_gain(model.unified(p), "T_load", "SOC")
