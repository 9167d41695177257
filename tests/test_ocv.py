"""Open-circuit-voltage curves (model.core.ocv) and what they do to the nonlinear battery's linearisation."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.interpolate

import model
from conftest import REPO
from model.core import subsystems
from model.core.statespace import EXTRA_OUTPUT_SIGNALS, STATES, UNIFIED_CONNECTIONS, UNIFIED_INPUTS, UNIFIED_OUTPUTS
from studies.settings import load_ocv

CELL = REPO / "data" / "ocv" / "chen2020_cell.csv"


@pytest.fixture(scope="module")
def cell():
    return load_ocv(CELL)


def test_the_shipped_cell_curve_and_its_provenance(cell):
    head = CELL.read_text().splitlines()[:6]
    assert any("PyBaMM" in line and "Chen2020" in line for line in head)
    assert cell(0.0) == pytest.approx(2.5, abs=1e-9) and cell(1.0) == pytest.approx(4.2, abs=1e-9)   # its cut-offs
    assert np.all(np.diff(cell.volts) > 0)


def test_interpolant_equals_scipy_pchip_with_its_derivative(cell):
    ref = scipy.interpolate.PchipInterpolator(cell.soc, cell.volts)
    s = np.linspace(0.0, 1.0, 4001)
    np.testing.assert_allclose(cell(s), ref(s), rtol=1e-13, atol=1e-13)
    np.testing.assert_allclose(cell.slope(s), ref.derivative()(s), rtol=1e-10, atol=1e-10)
    np.testing.assert_array_equal(cell(cell.soc), cell.volts)                 # through every point
    assert np.all(np.diff(cell(s)) > 0)                                       # monotone data, monotone curve


def test_complex_step_gives_the_slope(cell):
    s = np.array([0.013, 0.27, 0.5, 0.731, 0.999])
    h = 1e-30
    np.testing.assert_allclose(cell(s + 1j * h).imag / h, cell.slope(s), rtol=1e-12)
    pack = model.OCVCurve(cell.soc, cell.volts, 96)
    assert pack(0.5) == pytest.approx(96 * cell(0.5), rel=1e-15)
    assert pack.slope(0.5) == pytest.approx(96 * cell.slope(0.5), rel=1e-15)


def test_scalar_path_is_the_array_curve(cell):
    # OCVCurve.scalar (plain Python, per right-hand-side call) evaluates the same cubic as __call__: equal to
    # rounding inside the table and on both end tangents, and its complex step is the closed-form slope
    pack = model.OCVCurve(cell.soc, cell.volts, 96)
    s = np.r_[-0.03, cell.soc[0], np.linspace(0.0, 1.0, 997), cell.soc[-1], 1.04]
    got = np.array([pack.scalar(float(x)) for x in s])
    np.testing.assert_allclose(got, pack(s), rtol=1e-15, atol=0)
    h = 1e-30
    cs = np.array([pack.scalar(complex(x, h)) for x in s])
    np.testing.assert_allclose(cs.real, pack(s), rtol=1e-15, atol=0)
    np.testing.assert_allclose(cs.imag / h, pack.slope(s), rtol=1e-12, atol=1e-12 * 96)
    assert pack.scalar(0.4) == pytest.approx(96 * float(scipy.interpolate.PchipInterpolator(cell.soc, cell.volts)(0.4)),
                                             rel=1e-13)


def test_outside_the_table_the_curve_follows_the_end_tangents(cell):
    for end, s in ((0, -0.01), (-1, 1.02)):
        assert cell(s) == pytest.approx(cell.volts[end] + (s - cell.soc[end]) * cell.slope(cell.soc[end]), rel=1e-12)


@pytest.mark.parametrize("soc,volts,rule", [([0.0, 0.5, 0.5], [3, 3.5, 4], "strictly increasing"),
                                            ([0.0], [3.0], ">= 2 points"),
                                            ([0.0, 1.0], [3.0, float("nan")], "finite")])
def test_bad_tables_are_refused(soc, volts, rule):
    with pytest.raises(model.ParameterError, match=rule):
        model.OCVCurve(np.array(soc), np.array(volts))


def _composition(p, ocv, formulation="paper"):
    inputs = dict(UNIFIED_INPUTS)
    inputs.pop("Voc")
    return model.compose([subsystems.nonlinear_battery(p, formulation, ocv=ocv), subsystems.drivetrain(p)],
                         UNIFIED_CONNECTIONS, inputs, dict(UNIFIED_OUTPUTS, **EXTRA_OUTPUT_SIGNALS), states=STATES)


@pytest.mark.parametrize("formulation", ["paper", "thevenin"])
def test_a_flat_curve_linearises_to_the_papers_model(paper_params, formulation):
    """Voc(SOC) = 400 V everywhere: the Jacobian is the unified model's A (and B's T_load column)."""
    p = paper_params
    sys = _composition(p, model.OCVCurve.flat(p.battery.Voc), formulation)
    lti = model.unified(p, formulation)
    x, _ = model.equilibrium(lti, np.array([p.battery.Voc, 20.0]), {"SOC": 0.6})
    lin = model.linearize(sys, x, np.array([20.0]))
    np.testing.assert_allclose(lin.A, lti.A, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(lin.B[:, 0], np.asarray(lti.B)[:, 1], rtol=1e-12, atol=1e-15)


def test_a_real_curve_couples_soc_and_moves_its_pole(paper_params, cell):
    """The Chen2020 cell x 107 in series (~400 V at SOC 0.6): dVoc/dSOC enters the Vc row; the SOC
    pole leaves the origin by about -dVoc/dSOC / (Qnom R_dc), R_dc = Rs + Rth + Ra (the battery
    discharging through the DC resistance of the loop at a speed held by the back-EMF)."""
    p = paper_params
    pack = model.OCVCurve(cell.soc, cell.volts, 107)
    soc0 = 0.6
    sys = _composition(p, pack)
    x_eq, _ = model.equilibrium(sys, np.array([20.0]), {"SOC": soc0})
    lin = model.linearize(sys, x_eq, np.array([20.0]))
    b = p.battery
    lti_like = model.unified(p.replace(Voc=float(pack(soc0))))
    coupling = np.asarray(lin.A) - np.asarray(lti_like.A)
    expected = np.zeros((4, 4))
    expected[0, 3] = pack.slope(soc0) / (b.Rth * b.Cth)                 # d(dVc/dt)/dSOC, paper formulation
    np.testing.assert_allclose(coupling, expected, rtol=1e-9, atol=1e-12)
    lam = np.linalg.eigvals(lin.A)
    soc_pole = lam[np.argmin(np.abs(lam))]
    assert soc_pole.real < 0 and abs(soc_pole.imag) == 0
    d = p.drivetrain
    R = b.Rs + b.Rth + d.Ra
    # quasi-static estimate: ia = (Voc - Kv wm)/R with wm from the torque balance; d ia / d Voc = Beq/(Beq R + Kt Kv)
    estimate = -pack.slope(soc0) * d.Beq / (b.Qnom * (d.Beq * R + d.Kt * d.Kv))
    assert soc_pole.real == pytest.approx(estimate, rel=1e-3)
