"""Tests of model.control and studies.control (issue 13, closed-loop speed control).

Oracles: the PI rule's closed-loop poles in closed form on the drivetrain-only model; the LQR gains
against scipy's Riccati solver on matrices built here from ``model.drivetrain_only``; the margins of
python-control against an independent frequency sweep (and against a loop with known margins); the
composed closed loop against its fast evaluator; the linearised step against the nonlinear one;
the final-value theorem for the integral action; the inverter's voltage limit and anti-windup on the
nonlinear loop.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import types

import control as ct
import numpy as np
import pytest
import scipy.linalg
import scipy.optimize

import model
from model import control as mc
from studies import common
from studies import control as study
from studies.settings import ConfigError
from conftest import PAPER_YAML

CONFIG = common.load_config(PAPER_YAML)
P = common.parameters(CONFIG)
S = mc.with_defaults(CONFIG["studies"]["control"])
W0, T0 = S["wm_ref_rad_s"], S["T_load_Nm"]
#: the battery whose fast, large RC pair (corner ~110 rad/s) makes ignoring it optimistic (docs/control.md)
FAST_RC = dict(Rs=0.014, Rth=1.75, Cth=0.005)


@functools.lru_cache(maxsize=None)
def _design(kind, on, rule, params=None):
    p = P if params is None else P.replace(**dict(params))
    return mc.design(kind, p, on, rule, W0, T0, S["formulation"], S)


@functools.lru_cache(maxsize=None)
def _study():
    return study.compute(P, S)


# ---------------------------------------------------------------------------- the design model
@pytest.mark.parametrize("rule", mc.DUTY_RULES)
def test_drivetrain_only_design_model_is_model_drivetrain_only(rule):
    # the ideal DC link through the inverter and either duty rule: Va = Va_cmd, so the ia, wm block is
    # exactly model.drivetrain_only with its input Voc read as the armature voltage
    lin, op = mc.design_model(P, "drivetrain_only", rule, W0, T0)
    ref = model.drivetrain_only(P)
    names = list(lin.state_labels)
    ix = [names.index("ia"), names.index("wm")]
    np.testing.assert_allclose(np.asarray(lin.A)[np.ix_(ix, ix)], np.asarray(ref.A), rtol=1e-14, atol=1e-12)
    np.testing.assert_allclose(np.asarray(lin.B)[ix, 2], np.asarray(ref.B)[:, 0], rtol=1e-14)
    np.testing.assert_allclose(np.asarray(lin.B)[ix, 1], np.asarray(ref.B)[:, 1], rtol=1e-14)
    assert op.Vterm == P.battery.Voc and op.duty == pytest.approx((P.drivetrain.Ra * op.ia + P.drivetrain.Kv * W0)
                                                                   / P.battery.Voc, rel=1e-15)


def test_operating_point_is_a_steady_state_of_the_unified_plant():
    # the battery's steady state under idc = duty ia: Vterm = Voc - (Rs + Rth) idc and Va = duty Vterm
    op = mc.operating_point(P, "unified", W0, T0)
    b, d = P.battery, P.drivetrain
    idc = op.duty * op.ia
    assert op.Vterm == pytest.approx(b.Voc - (b.Rs + b.Rth) * idc, rel=1e-14)
    assert op.duty * op.Vterm == pytest.approx(d.Ra * op.ia + d.Kv * W0, rel=1e-13)
    assert op.Vc == pytest.approx(b.Rth * idc, rel=1e-14)          # thevenin: the RC-pair voltage
    with pytest.raises(ValueError, match="duty"):
        mc.operating_point(P, "drivetrain_only", 500.0, 0.0)        # needs Va > Voc


# ---------------------------------------------------------------------------- PI rule
def test_pi_gains_on_the_drivetrain_only_model_are_the_plant_tuning_rule():
    d = P.drivetrain
    g = _design("pi", "drivetrain_only", "nominal").gains
    base = model.control.blocks.tuning(d.La, d.Ra, d.Jeq)
    assert g["Kp_i"] == pytest.approx(d.La * base["wc_i"], rel=1e-13)
    assert g["Ki_i"] == pytest.approx(d.Ra * base["wc_i"], rel=1e-13)
    assert g["Kff"] == pytest.approx(d.Kv, rel=1e-13)
    assert g["Kp_w"] == pytest.approx(base["Kp_w"] / d.Kt, rel=1e-13)
    assert g["Ki_w"] == pytest.approx(base["Ki_w"] / d.Kt, rel=1e-13)


def test_pi_on_the_unified_model_cancels_the_loaded_armature_pole():
    # the unified design model's armature sees Ra + Rs duty^2 and the gain (Vterm - Rs duty ia)/Voc
    # (nominal rule, to first order): the rule's gains follow from them
    op = mc.operating_point(P, "unified", W0, T0)
    b, d = P.battery, P.drivetrain
    g = _design("pi", "unified", "nominal").gains
    gain = (op.Vterm - b.Rs * op.duty * op.ia) / b.Voc
    assert g["Kp_i"] == pytest.approx(d.La * g["wc_i"] / gain, rel=1e-9)
    assert g["Ki_i"] == pytest.approx((d.Ra + b.Rs * op.duty ** 2) * g["wc_i"] / gain, rel=1e-9)


@pytest.mark.parametrize("rule", mc.DUTY_RULES)
def test_pi_closed_loop_poles_are_the_ones_the_rule_places(rule):
    # on its design model: -Ra/La (the cancelled armature pole), the roots of
    # s (s + wc_i)(J s + B) + wc_i Kt (Kp_w s + Ki_w) = 0, and (measured rule) the sensor filter's -1/tau_f
    d, g = P.drivetrain, _design("pi", "drivetrain_only", rule).gains
    a = mc.analyse(P, _design("pi", "drivetrain_only", rule), "drivetrain_only", W0, T0)
    cubic = np.polymul(np.polymul([1.0, 0.0], [1.0, g["wc_i"]]), [d.Jeq, d.Beq])
    cubic = np.polyadd(cubic, g["wc_i"] * d.Kt * np.array([g["Kp_w"], g["Ki_w"]]))
    expected = list(np.roots(cubic)) + [-d.Ra / d.La] + ([-1.0 / S["dc_filter_tau_s"]] if rule == "measured" else [])
    got = sorted(a.poles, key=lambda z: (z.real, z.imag))
    expected = sorted(expected, key=lambda z: (z.real, z.imag))
    np.testing.assert_allclose(np.array(got), np.array(expected), rtol=1e-8)
    # the rule's fast-current approximation: a double pole near -wc_w/2
    slow = sorted(np.roots(cubic), key=lambda z: -z.real)[:2]
    assert all(abs(z + g["wc_w"] / 2) < 0.15 * g["wc_w"] for z in slow)


# ---------------------------------------------------------------------------- LQR
def test_lqr_gains_solve_the_riccati_equation_of_an_independent_build():
    dsg = _design("lqr", "drivetrain_only", "nominal")
    ref = model.drivetrain_only(P)
    A, b = np.asarray(ref.A), np.asarray(ref.B)[:, [0]]
    Aa = np.block([[A, np.zeros((2, 1))], [np.array([[0.0, -1.0, 0.0]])]])
    Ba = np.vstack([b, [[0.0]]])
    w = mc.LQR_WEIGHTS
    Q = np.diag([1 / w["ia_max_A"] ** 2, 1 / w["wm_max_rad_s"] ** 2, 1 / w["xi_max_rad"] ** 2])
    R = np.array([[1 / w["Va_max_V"] ** 2]])
    Sref = scipy.linalg.solve_continuous_are(Aa, Ba, Q, R)
    Kref = np.linalg.solve(R, Ba.T @ Sref).ravel()
    g = dsg.gains
    np.testing.assert_allclose([g["K"]["ia"], g["K"]["wm"], -g["kI"]], Kref, rtol=1e-8)
    S_ = dsg.extra["S"]
    res = Aa.T @ S_ + S_ @ Aa - S_ @ Ba @ np.linalg.solve(R, Ba.T @ S_) + Q
    assert np.max(np.abs(res)) < 1e-10 * np.max(np.abs(Q))
    # the integral gain of an LQR on a pure integrator error: sqrt(q_xi / r)
    assert g["kI"] == pytest.approx(w["Va_max_V"] / w["xi_max_rad"], rel=1e-6)


def test_lqr_composed_closed_loop_has_the_riccati_poles():
    dsg = _design("lqr", "drivetrain_only", "nominal")
    a = mc.analyse(P, dsg, "drivetrain_only", W0, T0)
    Aa, Ba = dsg.extra["A_aug"], dsg.extra["B_aug"]
    K = np.array([dsg.gains["K"]["ia"], dsg.gains["K"]["wm"], -dsg.gains["kI"]])
    expected = np.linalg.eigvals(Aa - Ba @ K[None, :])
    key = lambda z: (z.real, z.imag)   # noqa: E731
    np.testing.assert_allclose(sorted(a.poles, key=key), sorted(expected, key=key), rtol=1e-8)
    np.testing.assert_allclose(sorted(expected, key=key), sorted(dsg.extra["E"], key=key), rtol=1e-8)


def test_lqr_with_soc_in_the_design_model_cannot_move_the_soc_pole():
    # why design_lqr leaves SOC out: SOC feeds nothing back (its column of A is zero) and carries no weight, so
    # its mode at the origin is undetectable from the weights (PBH) and no state feedback moves it: the Riccati
    # equation has no stabilising solution. Whether a Riccati solver then raises or returns a "solution" with a
    # pole at ~1e-21 depends on the LAPACK kernel the CPU selects; the property below does not.
    lin, _ = mc.design_model(P, "unified", "nominal", W0, T0)
    names = list(lin.state_labels)
    n = len(names)
    Aa = np.zeros((n + 1, n + 1))
    Aa[:n, :n] = np.asarray(lin.A)
    Aa[n, names.index("wm")] = -1.0
    Ba = np.vstack([np.asarray(lin.B)[:, 2:3], [[0.0]]])
    q = np.zeros(n + 1)
    q[names.index("ia")], q[names.index("wm")], q[n] = 1e-4, 1.0, 100.0
    soc = names.index("SOC")
    assert np.all(Aa[:, soc] == 0.0)                              # SOC feeds no state, itself included
    # PBH: the SOC unit vector is an eigenvector of Aa at 0 that the weight cannot see, so (Aa, Q^1/2) is not
    # detectable at an eigenvalue on the imaginary axis
    v = np.zeros(n + 1)
    v[soc] = 1.0
    pbh = np.vstack([Aa, np.diag(np.sqrt(q))])
    assert np.linalg.norm(pbh @ v) == 0.0
    assert np.linalg.svd(pbh, compute_uv=False)[-1] <= 1e-12 * np.linalg.norm(pbh, 2)
    # any state feedback keeps the pole at the origin: the SOC column of Aa - Ba K stays zero whatever K is
    rng = np.random.default_rng(3)
    for _ in range(5):
        Acl = Aa - Ba @ (rng.standard_normal((1, n + 1)) * 100.0)
        assert np.min(np.abs(np.linalg.eigvals(Acl))) <= 1e-12 * np.linalg.norm(Acl, 2)
    # so a Riccati solver either refuses or returns a closed loop that keeps a pole at the origin
    try:
        _, _, E = ct.lqr(Aa, Ba, np.diag(q), np.array([[1 / 2500.0]]))
    except np.linalg.LinAlgError:
        return
    E = np.asarray(E)
    assert np.min(np.abs(E)) <= 1e-9 * np.max(np.abs(E))


def test_unified_lqr_excludes_soc_and_feeds_back_only_what_the_plant_has():
    dsg = _design("lqr", "unified", "measured")
    assert dsg.extra["states"] == ["Vc", "ia", "wm", "Vf", "xi"]
    sys = mc.closed_loop(P, dsg, "drivetrain_only")
    assert set(sys.info["feedback"]) == {"ia", "wm", "Vf"}         # no Vc on the ideal DC link
    assert set(mc.closed_loop(P, dsg, "unified").info["feedback"]) == {"Vc", "ia", "wm", "Vf"}


@pytest.mark.parametrize("kind", mc.DESIGNS)
def test_equilibrium_is_at_rest_except_soc(kind):
    sys = mc.closed_loop(P, _design(kind, "drivetrain_only", "measured"), "unified")
    x, u = mc.equilibrium(P, sys, W0, T0)
    f = np.asarray(sys.dynamics(0, x, u))
    names = list(sys.state_labels)
    soc = names.index("SOC")
    y = dict(zip(sys.output_labels, sys.output(0, x, u)))
    assert np.max(np.abs(np.delete(f, soc) / np.maximum(np.abs(np.delete(x, soc)), 1.0))) < 1e-10
    assert f[soc] == pytest.approx(-y["iL"] / P.battery.Qnom, rel=1e-12)      # the coulomb count drifts
    assert x[names.index("wm")] == pytest.approx(W0, rel=1e-12)


def test_equilibrium_refuses_a_point_that_is_not_at_rest(monkeypatch):
    # a start Newton cannot repair (here: a wrong operating point, and Newton not converging from it) must be an
    # error, not a silently returned non-equilibrium whose poles and margins would then be reported
    sys = mc.closed_loop(P, _design("pi", "drivetrain_only", "nominal"), "unified")
    x_ok, _ = mc.equilibrium(P, sys, W0, T0)
    real_op = mc.operating_point
    monkeypatch.setattr(mc.loop, "operating_point",
                        lambda *a, **k: dataclasses.replace(real_op(*a, **k), ia=1.2 * real_op(*a, **k).ia))
    monkeypatch.setattr(scipy.optimize, "root", lambda fun, z0, **kw: types.SimpleNamespace(
        success=False, x=z0, message="did not converge"))
    with pytest.raises(ValueError, match=r"no equilibrium of .* at wm_ref = 300.0 rad/s, T_load = 50.0 N m: the states still move"):
        mc.equilibrium(P, sys, W0, T0)
    monkeypatch.setattr(mc.loop, "operating_point", real_op)
    x, _ = mc.equilibrium(P, sys, W0, T0)                  # the analytic start itself is at rest: accepted
    np.testing.assert_allclose(x, x_ok, rtol=1e-9)


# ---------------------------------------------------------------------------- margins
def test_margins_of_a_loop_with_known_margins():
    # L = k / (s (s + 1)(s + 2)): phase crossover at sqrt(2), gain margin 6/k
    k = 2.0
    L = ct.ss(ct.tf([k], [1.0, 3.0, 2.0, 0.0]))
    real = (np.asarray(L.A), np.asarray(L.B), np.asarray(L.C), np.asarray(L.D))
    m = mc.margins(real)
    assert m["gain_margin"] == pytest.approx(6.0 / k, rel=1e-6)
    assert m["phase_crossover_rad_s"] == pytest.approx(math.sqrt(2.0), rel=1e-6)
    wc = m["gain_crossover_rad_s"]
    assert abs(k / (1j * wc * (1j * wc + 1) * (1j * wc + 2))) == pytest.approx(1.0, rel=1e-5)   # FRD interpolation
    assert m["phase_margin_deg"] == pytest.approx(180 - 90 - math.degrees(math.atan(wc) + math.atan(wc / 2)), abs=1e-3)
    assert m["delay_margin_s"] == pytest.approx(math.radians(m["phase_margin_deg"]) / wc, rel=1e-9)


def test_an_unstable_loop_has_no_delay_margin():
    # L = 8 / (s (s + 1)(s + 2)): beyond the gain margin of 6, the closed loop is unstable and the phase margin
    # negative; PM/w_gc taken modulo 360 would report the delay to the next crossing as a positive margin
    L = ct.ss(ct.tf([8.0], [1.0, 3.0, 2.0, 0.0]))
    real = (np.asarray(L.A), np.asarray(L.B), np.asarray(L.C), np.asarray(L.D))
    assert not mc.closes_stable(real) and mc.closes_stable((real[0], real[1], real[2] / 4, real[3]))
    for m in (mc.margins(real), mc.margins_sweep(real)):
        assert m["phase_margin_deg"] < 0 and m["gain_margin"] == pytest.approx(6.0 / 8.0, rel=1e-6)
        assert m["delay_margin_s"] == 0.0


def test_signed_gain_margin_names_the_direction():
    # L = k / (s (s + 1)(s + 2)), gain margin 6/k: an increase margin for k = 2 (+9.54 dB), a reduction margin
    # for k = 8, whose closed loop is unstable and restabilises when the gain falls by 6/8 (-2.50 dB); the size
    # gain_margin_db is the same |20 log10| either way
    for k, want in ((2.0, 20 * math.log10(3.0)), (8.0, 20 * math.log10(0.75))):
        L = ct.ss(ct.tf([k], [1.0, 3.0, 2.0, 0.0]))
        real = (np.asarray(L.A), np.asarray(L.B), np.asarray(L.C), np.asarray(L.D))
        for m in (mc.margins(real), mc.margins_sweep(real)):
            assert m["gain_margin_signed_db"] == pytest.approx(want, rel=1e-6)
            assert m["gain_margin_db"] == pytest.approx(abs(want), rel=1e-6)
    lag = ct.ss(ct.tf([1.0], [1.0, 1.0]))                 # a first-order lag never reaches -180 deg
    m = mc.margins((np.asarray(lag.A), np.asarray(lag.B), np.asarray(lag.C), np.asarray(lag.D)))
    assert math.isinf(m["gain_margin_signed_db"]) and m["phase_crossings"] == 0


def test_fast_rc_unified_gain_margin_is_a_reduction_margin():
    # the set that flips 6.4.5-d: on the unified plant (nominal rule) the loop has a gain-*reduction* margin,
    # 20 log10(gain_margin) < 0, while gain_margin_db is its size; the measured rule's is an increase margin
    m = mc.margin_comparison(P.replace(**FAST_RC), S)
    nom, mea = m[("nominal", "unified")], m[("measured", "unified")]
    assert nom["gain_margin"] < 1 and nom["gain_margin_signed_db"] == pytest.approx(-nom["gain_margin_db"], rel=1e-12)
    assert nom["gain_margin_signed_db"] == pytest.approx(20 * math.log10(nom["gain_margin"]), rel=1e-12)
    assert mea["gain_margin"] > 1 and mea["gain_margin_signed_db"] == pytest.approx(mea["gain_margin_db"], rel=1e-12)


def test_drivetrain_with_rs_plant_is_the_limit_of_its_neighbours():
    # the element-split plant (DC link Voc - Rs idc, no state) is the ideal one at Rs = 0 and the battery's limit
    # for a vanishing RC pair (Rth -> 0: the pair's impedance vanishes at every frequency and in steady state)
    def pm(p, plant):
        m = mc.margin_comparison(p, S, plants=(plant,))
        return [m[(rule, plant)][k] for rule in mc.DUTY_RULES for k in ("phase_margin_deg", "delay_margin_s")]

    np.testing.assert_allclose(pm(P.replace(Rs=0.0), "drivetrain_with_Rs"), pm(P, "drivetrain_only"), rtol=1e-9)
    tiny = P.replace(Rth=1e-9)
    np.testing.assert_allclose(pm(tiny, "unified"), pm(tiny, "drivetrain_with_Rs"), rtol=1e-5)   # grid interpolation
    op = mc.operating_point(P, "drivetrain_with_Rs", W0, T0)
    assert op.Vterm == pytest.approx(P.battery.Voc - P.battery.Rs * op.duty * op.ia, rel=1e-12)
    assert op.duty * op.Vterm == pytest.approx(op.Va, rel=1e-12)
    with pytest.raises(ValueError, match="plant"):
        mc.margin_comparison(P, S, plants=("drivetrain_Rs",))


@pytest.mark.parametrize("params", [None, tuple(FAST_RC.items()), (("Rth", 1.0), ("Cth", 0.002))])
@pytest.mark.parametrize("rule", mc.DUTY_RULES)
def test_margins_two_ways_agree(params, rule):
    # python-control's stability_margins on the exact response vs the sweep of |L| and arg L refined by Brent
    p = P if params is None else P.replace(**dict(params))
    for plant in mc.PLANTS:
        L = mc.loop_transfer(p, _design("pi", "drivetrain_only", rule, params), plant, W0, T0)
        a, b = mc.margins(L), mc.margins_sweep(L, mc.frequency_grid(L, 200))
        for k in ("gain_margin_db", "phase_margin_deg", "delay_margin_s", "gain_crossover_rad_s"):
            if math.isinf(a[k]) or math.isnan(a[k]):
                assert a[k] == b[k] or (math.isnan(a[k]) and math.isnan(b[k])), k
            else:
                assert a[k] == pytest.approx(b[k], rel=1e-4), (k, plant)   # spline interpolation, 30 per decade
        assert a["stability_margin"] == pytest.approx(b["stability_margin"], rel=2e-3)
        assert L[3][0, 0] == 0 and b["stability_margin"] <= 1.0 + 1e-9     # strictly proper: |1 + L| -> 1


@pytest.mark.parametrize("kind", mc.DESIGNS)
def test_battery_share_marks_the_soc_and_rc_poles(kind):
    # Analysis.battery_share (model.analysis.modes.participation_factors, the SOC integrator deflated) against the
    # Perez-Arriaga factors of the full matrix by LAPACK (|V * inv(V)^T|, columns normalised): the SOC pole and
    # the RC pair's pole (-1/(Rth Cth)) are the battery's (share 1), the drive's poles are not (share ~0)
    a = mc.analyse(P, _design(kind, "unified", "measured"), "unified", W0, T0)
    lam, V = np.linalg.eig(np.asarray(a.linear.A))
    full = np.abs(V * np.linalg.inv(V).T)
    full = full / full.sum(axis=0)
    rows = [j for j, n in enumerate(a.linear.state_labels) if n in ("Vc", "SOC")]
    ref = full[rows][:, [int(np.argmin(np.abs(lam - p_))) for p_ in a.poles]].sum(axis=0)
    share = a.battery_share
    np.testing.assert_allclose(share, ref, rtol=0, atol=1e-9)
    rc = int(np.argmin(np.abs(a.poles + 1.0 / (P.battery.Rth * P.battery.Cth))))
    soc = int(np.argmin(np.abs(a.poles)))
    assert share[soc] == 1.0 and share[rc] > 0.99
    assert np.all(np.delete(share, [rc, soc]) < 0.01)


def test_loop_transfer_has_no_soc_state_and_its_closed_loop_matches_the_poles():
    # the cut is at the plant input: closing L with unit negative feedback gives back the closed-loop poles
    # (those L can see: SOC, and on the ideal DC link the sensor filter, are removed exactly)
    dsg = _design("pi", "drivetrain_only", "nominal")
    A, b, c, d = mc.loop_transfer(P, dsg, "unified", W0, T0)
    a = mc.analyse(P, dsg, "unified", W0, T0)
    assert A.shape[0] == a.linear.nstates - 1                       # all but SOC
    closed = np.linalg.eigvals(A - b @ c / (1.0 + d[0, 0]))
    key = lambda z: (z.real, z.imag)   # noqa: E731
    np.testing.assert_allclose(sorted(closed, key=key), sorted(a.dynamic_poles, key=key), rtol=1e-7)


@pytest.mark.parametrize("params", [None, tuple(FAST_RC.items())])
def test_loop_at_the_duty_is_the_hand_derived_one(params):
    # an oracle for the break point itself (closing L at any cut gives the same poles): the nominal-rule PI on the
    # unified plant (thevenin), linearised by hand at the operating point. With Z(s) = Rs + Rth/(1 + s Rth Cth),
    # dVterm = -Z didc, didc = ia0 dd + d0 dia, dVa = Vterm0 dd + d0 dVterm, the armature
    # (La s + Ra + d0^2 Z + Kv Kt/(J s + B)) dia = (Vterm0 - d0 Z ia0) dd, dwm = Kt/(J s + B) dia, and the controller
    # duty_cmd = [Ci (-Cw dwm - dia) + Kff dwm] / Voc; L = -duty_cmd/dd
    p = P if params is None else P.replace(**dict(params))
    d, b = p.drivetrain, p.battery
    g = _design("pi", "drivetrain_only", "nominal", params).gains
    op = mc.operating_point(p, "unified", W0, T0)
    L = mc.loop_transfer(p, _design("pi", "drivetrain_only", "nominal", params), "unified", W0, T0)
    w = np.logspace(-3, 5, 81)
    s = 1j * w
    Z = b.Rs + b.Rth / (1 + s * b.Rth * b.Cth)
    mech = d.Jeq * s + d.Beq
    Pi = (op.Vterm - op.duty * Z * op.ia) / (d.La * s + d.Ra + op.duty ** 2 * Z + d.Kv * d.Kt / mech)
    Pw = d.Kt / mech * Pi
    Ci, Cw = g["Kp_i"] + g["Ki_i"] / s, g["Kp_w"] + g["Ki_w"] / s
    expected = -(Ci * (-Cw * Pw - Pi) + g["Kff"] * Pw) / b.Voc
    np.testing.assert_allclose(mc.loop_response(L, w), expected, rtol=1e-8)


@pytest.mark.parametrize("kind", mc.DESIGNS)
def test_duty_rules_coincide_on_the_ideal_dc_link(kind):
    a = [mc.analyse(P, _design(kind, "drivetrain_only", r), "drivetrain_only", W0, T0).margins for r in mc.DUTY_RULES]
    for k in ("phase_margin_deg", "delay_margin_s", "stability_margin"):
        assert a[0][k] == pytest.approx(a[1][k], rel=1e-9)


# ---------------------------------------------------------------------------- step load
def test_integral_action_gives_zero_steady_state_speed_error():
    # final value: the closed loop's DC gain T_load -> wm is 0 with integral action, while the plant alone
    # loses speed under load
    for kind in mc.DESIGNS:
        for plant in mc.PLANTS:
            a = mc.analyse(P, _design(kind, "drivetrain_only", "nominal"), plant, W0, T0)
            assert abs(a.speed_error_per_load) < 1e-10
    assert model.dc_gain(model.drivetrain_only(P), "T_load", "wm") < -0.01
    table, _, _ = _study()
    assert np.all(np.abs(table["speed_error_per_load_rad_s_per_Nm"]) < 1e-10)


def test_linearised_step_matches_the_nonlinear_loop():
    dsg = _design("pi", "drivetrain_only", "nominal")
    a = mc.analyse(P, dsg, "unified", W0, T0)
    lin = mc.linear_step(a, S["T_load_step_Nm"], S["t_step_s"], 1.0, S["dt_s"])
    nl = mc.load_pulse(P, dsg, "unified", W0, T0, T0 + S["T_load_step_Nm"], S["t_step_s"], 10.0, 1.0, S["dt_s"],
                       rtol=1e-9)
    ml, mn = mc.rejection_metrics(lin, W0, S["t_step_s"]), mc.rejection_metrics(nl, W0, S["t_step_s"])
    assert ml["speed_dip_rad_s"] == pytest.approx(mn["speed_dip_rad_s"], rel=1e-3)
    assert ml["peak_current_A"] == pytest.approx(mn["peak_current_A"], rel=1e-3)
    assert ml["vterm_sag_V"] == pytest.approx(mn["vterm_sag_V"], rel=1e-2)


def test_study_table_contract_and_numbers():
    table, sat, _ = _study()
    assert list(table.columns) == study.TABLE_COLUMNS and list(sat.columns) == study.SATURATION_COLUMNS
    assert len(table) == len(mc.DESIGNS) * len(mc.PLANTS) ** 2 * len(mc.DUTY_RULES)
    assert not table.duplicated(["design", "designed_on", "evaluated_on", "duty_rule"]).any()
    assert table["stable"].all()
    on_ideal = table["evaluated_on"] == "drivetrain_only"
    assert (table.loc[on_ideal, "vterm_sag_V"] == 0).all() and (table.loc[~on_ideal, "vterm_sag_V"] > 0).all()
    # on the unified plant the slowest pole is the battery's RC pole -1/(Rth Cth), not the controller's
    rc = 1.0 / (P.battery.Rth * P.battery.Cth)
    assert np.allclose(table.loc[~on_ideal, "slowest_decay_1_s"], rc, rtol=0.01)
    assert (table.loc[~on_ideal, "slowest_drive_decay_1_s"] > 100 * rc).all()
    assert (table["recovery_time_2pct_s"] > 0).all() and table["recovered"].all()
    # a blank gain margin is exactly an infinite one: no phase crossing of -180 deg
    assert (table["gain_margin"].isna() == (table["phase_crossings"] == 0)).all()
    # the load step slows the drive on every loop (a sign check only; the dip's value is checked against the
    # nonlinear loop in test_linearised_step_matches_the_nonlinear_loop)
    assert (table["speed_dip_rad_s"] > 0).all()


def _raw_config() -> dict:
    import yaml

    return yaml.safe_load(PAPER_YAML.read_text())


def test_pipeline_fills_the_models_defaults():
    # model.control.DEFAULTS is the one copy: the schema names it (x-defaults-from) and has no values of its own;
    # the pipeline's validation fills a config without studies.control with exactly these, and a partial
    # section keeps its own values with the rest filled (nested sections included)
    import yaml
    from studies.settings import SCHEMA, validate_schema

    node = yaml.safe_load(SCHEMA.read_text())["properties"]["studies"]["properties"]["control"]
    assert node["x-defaults-from"] == "model.control.DEFAULTS"
    assert not any("default" in sub for sub in node["properties"].values() if "properties" not in sub)
    cfg = _raw_config()
    del cfg["studies"]["control"]
    validate_schema(cfg)
    assert cfg["studies"]["control"] == mc.DEFAULTS and cfg["studies"]["control"] is not mc.DEFAULTS
    cfg = _raw_config()
    cfg["studies"]["control"] = {"wm_ref_rad_s": 250.0, "lqr": {"ia_max_A": 80.0}}
    validate_schema(cfg)
    want = dict(mc.DEFAULTS, wm_ref_rad_s=250.0, lqr=dict(mc.DEFAULTS["lqr"], ia_max_A=80.0))
    assert cfg["studies"]["control"] == want
    assert mc.DEFAULTS["wm_ref_rad_s"] == 300.0 and mc.DEFAULTS["lqr"]["ia_max_A"] == 100.0   # not written through


@pytest.mark.parametrize("change", ["extra", "missing"])
def test_schema_and_model_defaults_must_name_the_same_keys(monkeypatch, change):
    from studies.settings import load_schema

    if change == "extra":
        monkeypatch.setitem(mc.DEFAULTS, "gain_boost", 2.0)
        with pytest.raises(ConfigError, match=r"studies\.properties\.control.*keys \['gain_boost'\] the schema does not"):
            load_schema()
    else:
        monkeypatch.setitem(mc.DEFAULTS, "saturation", {k: v for k, v in mc.DEFAULTS["saturation"].items() if k != "rtol"})
        with pytest.raises(ConfigError, match=r"control\.saturation.*lack \['rtol'\]"):
            load_schema()

def test_bad_settings_are_refused_with_the_key():
    with pytest.raises(ConfigError, match="studies.control.t_step_s"):
        study.check_settings({**S, "t_step_s": 5.0})
    with pytest.raises(ConfigError, match="studies.control.saturation.t_release_s"):
        study.check_settings({**S, "saturation": {**S["saturation"], "t_release_s": 0.05}})


def test_an_unreachable_operating_point_is_refused_with_the_key():
    # 500 rad/s needs Va > Voc = 400 V (Kv = 1): named by its config key, before any design is attempted
    with pytest.raises(ConfigError, match=r"studies\.control\.wm_ref_rad_s = 500\.0: .*duty"):
        study.compute(P, {**S, "wm_ref_rad_s": 500.0})
    with pytest.raises(ConfigError, match=r"studies\.control\.saturation\.wm_ref_rad_s = 450\.0"):
        study.compute(P, {**S, "saturation": {**S["saturation"], "wm_ref_rad_s": 450.0}})


# ---------------------------------------------------------------------------- saturation
def test_voltage_limit_is_respected_and_anti_windup_helps():
    _, sat, runs = _study()
    # |Va| <= Vterm holds by construction (Va = clip(duty) Vterm); what the run must show is that the limit is reached
    np.testing.assert_allclose(sat["max_va_over_vterm"], 1.0, rtol=0, atol=1e-12)
    assert (sat["time_at_voltage_limit_s"] > 0.5).all()             # the pulse does drive the limit
    for kind in mc.DESIGNS:
        on = sat[(sat["design"] == kind) & sat["anti_windup"]].iloc[0]
        off = sat[(sat["design"] == kind) & ~sat["anti_windup"]].iloc[0]
        rec_on = on["recovery_time_2pct_s"] if on["recovered"] else math.inf
        rec_off = off["recovery_time_2pct_s"] if off["recovered"] else math.inf
        assert on["recovered"] and rec_on < 0.8 * rec_off, kind
        assert on["time_at_voltage_limit_s"] < 0.8 * off["time_at_voltage_limit_s"], kind
        assert on["overshoot_rad_s"] <= off["overshoot_rad_s"], kind
        # the same dip: during the pulse the loop sits at the limit whatever its integrators do
        assert on["speed_dip_rad_s"] == pytest.approx(off["speed_dip_rad_s"], rel=1e-3)
        sim = runs[("saturation", kind, True)]
        assert np.all(np.abs(sim["Va"]) <= sim["Vterm"] * (1 + 1e-12))
    lqr_on = sat[(sat["design"] == "lqr") & sat["anti_windup"]].iloc[0]
    lqr_off = sat[(sat["design"] == "lqr") & ~sat["anti_windup"]].iloc[0]
    assert lqr_on["overshoot_rad_s"] < 0.5 * lqr_off["overshoot_rad_s"]


def test_without_the_limit_the_pulse_needs_more_than_the_dc_link():
    # the saturation scenario is beyond the drive: its steady state at wm_ref under the pulse needs duty > 1
    sat = S["saturation"]
    with pytest.raises(ValueError):
        mc.operating_point(P, "unified", sat["wm_ref_rad_s"], sat["T_load_Nm"])
