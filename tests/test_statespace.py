"""Physics tests of model.core.statespace: the paper's matrices (Figure 3), its poles (Figure 12), the
characteristic polynomial expanded by hand, and the Thevenin formulation's relation to the paper's.
"""

from __future__ import annotations

import numpy as np
import pytest

import model
from conftest import assert_equal_to_rounding, fig3_matrices

# The paper's Section 5.3 parameters (Figure 2), written out here, not read from the code.
Voc, Rs, Rth, Cth, Qnom_Ah = 400.0, 0.04, 0.02, 10000.0, 100
Qnom = Qnom_Ah * 3600
Ra, La, Kt, Kv, Jeq, Beq = 0.05, 0.001, 1.0, 1.0, 1.5, 0.01

@pytest.mark.parametrize("formulation", ["paper", "thevenin"])
@pytest.mark.parametrize("changes", [{}, {"Cth": 2000.0, "Rth": 0.08, "Rs": 0.0}, {"Kt": 1.3, "Kv": 0.7, "Beq": 0.0}])
def test_interconnection_equals_the_hand_written_matrices(paper_params, formulation, changes):
    """The unified model is the battery and drivetrain subsystems joined by Va = Vterm, iL = ia;
    it equals the hand-written oracle (Fig. 3 for the paper) to rounding, zeros exactly."""
    p = paper_params.replace(**changes)
    A, B = model.unified_matrices(p, formulation)
    A0, B0 = fig3_matrices(p, formulation)
    assert_equal_to_rounding(A, A0)
    assert_equal_to_rounding(B, B0)
    sys = model.unified(p, formulation)
    assert_equal_to_rounding(sys.A, A0)
    assert tuple(sys.state_labels) == ("Vc", "ia", "wm", "SOC")


def test_figure_3_A_and_B_exactly(paper_params):
    A, B = model.unified_matrices(paper_params, "paper")
    # the same matrices as decimal numbers, so a transcription slip above cannot hide
    np.testing.assert_allclose(A, [[-0.005, -1e-4, 0, 0], [1000, -90, -1000, 0],
                                   [0, 1 / 1.5, -0.01 / 1.5, 0], [0, -1 / 360000, 0, 0]], rtol=1e-15)
    np.testing.assert_allclose(B, [[0.005, 0], [0, 0], [0, -1 / 1.5], [0, 0]], rtol=1e-15)


def test_unified_statespace_C_is_identity_and_D_zero(paper_params):
    for f in model.FORMULATIONS:
        sys = model.unified(paper_params, f)
        np.testing.assert_array_equal(sys.A, model.unified_matrices(paper_params, f)[0])
        np.testing.assert_array_equal(sys.C, np.eye(4))
        np.testing.assert_array_equal(sys.D, np.zeros((4, 2)))
        assert tuple(sys.state_labels) == model.STATES == ("Vc", "ia", "wm", "SOC")
        assert tuple(sys.input_labels) == model.INPUTS == ("Voc", "T_load")
        assert tuple(sys.output_labels) == model.STATES


@pytest.mark.parametrize("formulation", ["paper", "thevenin"])
def test_figure_12_unified_poles(paper_params, formulation):
    poles = np.linalg.eigvals(model.unified(paper_params, formulation).A)
    assert np.all(poles.imag == 0)  # all real: no oscillatory mode in the unified model
    poles = np.sort(poles.real)
    # Figure 12 prints "0 -81.8535 -8.1532 -0.0050"
    np.testing.assert_allclose(poles, [-81.8535, -8.1532, -0.0050, 0.0], rtol=0, atol=5e-5)
    assert poles[-1] == 0.0  # SOC: an exact integrator, not a slow pole
    np.testing.assert_array_equal(np.round(poles, 4), [-81.8535, -8.1532, -0.0050, 0.0])


def test_figure_12_drivetrain_only_poles(paper_params):
    poles = np.linalg.eigvals(model.drivetrain_only(paper_params).A)
    poles = poles[np.argsort(-poles.imag)]
    np.testing.assert_allclose(poles, [-25.0033 + 6.4679j, -25.0033 - 6.4679j], rtol=0, atol=5e-5)
    np.testing.assert_array_equal(np.round(poles.real, 4), [-25.0033, -25.0033])
    np.testing.assert_array_equal(np.round(poles.imag, 4), [6.4679, -6.4679])
    # Figure 5's A_dt
    assert_equal_to_rounding(model.drivetrain_only(paper_params).A, [[-Ra / La, -Kv / La], [Kt / Jeq, -Beq / Jeq]])


def _charpoly_by_hand(p) -> np.ndarray:
    """det(sI - A) of the unified model, expanded by hand.

    With a = 1/(Rth Cth), r = (Ra+Rs)/La, b = Beq/Jeq, k = Kt Kv/(La Jeq) and SOC's zero column
    giving the factor s, expansion along the first row of the 3x3 block gives, for both
    formulations (the off-diagonal Vc-ia pair is (-1/Cth, 1/La) or (1/Cth, -1/La)):

        det = s * [ (s + a) ((s + r)(s + b) + k) + (s + b)/(Cth La) ]
            = s^4 + (a + r + b) s^3 + (r b + k + a (r + b) + 1/(Cth La)) s^2
              + (a (r b + k) + b/(Cth La)) s
    """
    bt, d = p.battery, p.drivetrain
    a = 1 / (bt.Rth * bt.Cth)
    r = (d.Ra + bt.Rs) / d.La
    b = d.Beq / d.Jeq
    k = d.Kt * d.Kv / (d.La * d.Jeq)
    g = 1 / (bt.Cth * d.La)
    return np.array([1.0, a + r + b, r * b + k + a * (r + b) + g, a * (r * b + k) + b * g, 0.0])


@pytest.mark.parametrize("formulation", ["paper", "thevenin"])
@pytest.mark.parametrize("changes", [{}, {"Cth": 2000.0, "Rth": 0.08}, {"Rs": 0.0, "Beq": 0.0},
                                     {"Kt": 1.3, "Kv": 0.7, "La": 3e-4, "Jeq": 4.0}])
def test_characteristic_polynomial_matches_hand_expansion(paper_params, formulation, changes):
    p = paper_params.replace(**changes)
    A, _ = model.unified_matrices(p, formulation)
    expected = _charpoly_by_hand(p)
    got = np.poly(A)
    np.testing.assert_allclose(got[:4], expected[:4], rtol=1e-10)
    assert abs(got[4]) <= 1e-12 * abs(expected[3])  # the factor s: SOC


def test_characteristic_polynomial_numbers(paper_params):
    # the paper's numbers, by hand: a = 0.005, r = 90, b = 1/150, k = 2000/3, 1/(Cth La) = 0.1
    expected = [1, 0.005 + 90 + 1 / 150, 90 / 150 + 2000 / 3 + 0.005 * (90 + 1 / 150) + 0.1,
                0.005 * (90 / 150 + 2000 / 3) + 0.1 / 150, 0]
    np.testing.assert_allclose(_charpoly_by_hand(paper_params), expected, rtol=1e-14)


def test_drivetrain_characteristic_polynomial(paper_params):
    # det(sI - A_dt) = s^2 + (Ra/La + Beq/Jeq) s + (Ra Beq + Kt Kv)/(La Jeq)
    expected = [1, Ra / La + Beq / Jeq, (Ra * Beq + Kt * Kv) / (La * Jeq)]
    np.testing.assert_allclose(np.poly(model.drivetrain_only(paper_params).A), expected, rtol=1e-12)
    A_rs = model.drivetrain_only(paper_params, include_Rs=True).A
    np.testing.assert_allclose(np.poly(A_rs), [1, (Ra + Rs) / La + Beq / Jeq,
                                               ((Ra + Rs) * Beq + Kt * Kv) / (La * Jeq)], rtol=1e-12)


def test_soc_feeds_nothing_back(paper_params):
    for f in model.FORMULATIONS:
        A, B = model.unified_matrices(paper_params, f)
        np.testing.assert_array_equal(A[:, 3], 0.0)
        np.testing.assert_array_equal(B[3], 0.0)
        np.testing.assert_array_equal(A[3], [0, -1 / Qnom, 0, 0])  # dSOC/dt = -ia/Qnom


def test_thevenin_is_the_paper_under_vc_sign_change(paper_params):
    """Vc_paper = Voc - Vc_thevenin: for the homogeneous part T = diag(-1, 1, 1, 1)."""
    Ap, Bp = model.unified_matrices(paper_params, "paper")
    At, Bt = model.unified_matrices(paper_params, "thevenin")
    T = np.diag([-1.0, 1, 1, 1])
    np.testing.assert_array_equal(At, T @ Ap @ T)
    np.testing.assert_array_equal(Bt[:, 1], Bp[:, 1])  # T_load enters the same way
    # Voc: the paper feeds the capacitor node (1/(Rth Cth)), Thevenin the armature loop (1/La)
    assert_equal_to_rounding(Bp[:, 0], [1 / (Rth * Cth), 0, 0, 0])
    assert_equal_to_rounding(Bt[:, 0], [0, 1 / La, 0, 0])


def test_thevenin_equations_written_from_the_circuit(paper_params):
    A, B = model.unified_matrices(paper_params, "thevenin")
    A0, B0 = fig3_matrices(paper_params, "thevenin")   # Cth dVc/dt = ia - Vc/Rth ; La dia/dt = Voc - Vc - ...
    assert_equal_to_rounding(A, A0)
    assert_equal_to_rounding(B, B0)


@pytest.mark.parametrize("formulation", ["paper", "thevenin"])
def test_extended_outputs_vterm_and_te(paper_params, formulation):
    sys = model.unified(paper_params, formulation, extended=True)
    assert tuple(sys.output_labels) == model.STATES + model.EXTRA_OUTPUTS
    C, D = np.asarray(sys.C), np.asarray(sys.D)
    x = np.array([390.0, 120.0, 300.0, 0.7])
    u = np.array([Voc, 25.0])
    y = C @ x + D @ u
    vterm = x[0] - Rs * x[1] if formulation == "paper" else Voc - x[0] - Rs * x[1]
    assert y[4] == pytest.approx(vterm, rel=1e-15)
    assert y[5] == pytest.approx(Kt * x[1], rel=1e-15)
    np.testing.assert_array_equal(y[:4], x)


def test_initial_state_vector(paper_params):
    np.testing.assert_array_equal(model.initial_state_vector(paper_params, "paper"), [400.0, 0, 0, 1.0])
    # the RC pair of a rested battery carries no voltage
    np.testing.assert_array_equal(model.initial_state_vector(paper_params, "thevenin"), [0.0, 0, 0, 1.0])
    q = paper_params.replace(Vc=390.0, ia=10.0, wm=5.0, SOC=0.8)
    np.testing.assert_array_equal(model.initial_state_vector(q, "thevenin"), [10.0, 10.0, 5.0, 0.8])


def test_battery_only_is_section_4_3_2(paper_params):
    sys = model.battery_only(paper_params, "paper")
    np.testing.assert_array_equal(sys.A, [[-1 / (Rth * Cth), 0], [0, 0]])
    np.testing.assert_array_equal(sys.B, [[1 / (Rth * Cth), -1 / Cth], [0, -1 / Qnom]])
    # y = [Vc, SOC, Vterm]; Vterm = Vc - Rs iL
    np.testing.assert_array_equal(np.asarray(sys.C)[2], [1, 0])
    np.testing.assert_array_equal(np.asarray(sys.D)[2], [0, -Rs])
    th = model.battery_only(paper_params, "thevenin")
    np.testing.assert_array_equal(th.B, [[0, 1 / Cth], [0, -1 / Qnom]])
    np.testing.assert_array_equal(np.asarray(th.D)[2], [1, -Rs])


def test_battery_only_dc_terminal_voltage(paper_params):
    """At DC with load current iL: Vterm = Voc - (Rs + Rth) iL in both formulations."""
    iL = 100.0
    for f in model.FORMULATIONS:
        sys = model.battery_only(paper_params, f)
        A, B, C, D = (np.asarray(m) for m in (sys.A, sys.B, sys.C, sys.D))
        vc = np.linalg.solve(A[:1, :1], -(B[:1] @ [Voc, iL]))[0]
        vterm = C[2, 0] * vc + D[2] @ [Voc, iL]
        assert vterm == pytest.approx(Voc - (Rs + Rth) * iL, rel=1e-14)


def test_unknown_formulation_is_rejected(paper_params):
    for fn in (model.unified, model.unified_matrices, model.battery_only, model.initial_state_vector):
        with pytest.raises(ValueError, match="formulation"):
            fn(paper_params, "norton")


def test_larger_cth_moves_the_electrochemical_pole_towards_the_axis(paper_params):
    """Paper 6.4.3, first bullet, on its own sweep (Figure 6): the slowest non-zero pole ~ -1/(Rth Cth)."""
    slow = []
    for c in (2000.0, 5000.0, 10000.0, 20000.0, 50000.0):
        poles = np.linalg.eigvals(model.unified(paper_params.replace(Cth=c)).A)
        slow.append(max(pl.real for pl in poles if abs(pl) > 0))
        assert slow[-1] == pytest.approx(-1 / (Rth * c), rel=2e-3)
    assert np.all(np.diff(slow) > 0)
