"""The nonlinear vehicle plant (model.core.subsystems.vehicle_drivetrain with a nonlinear battery) and its
linearisation: with a flat OCV curve and the mapped lumped parameters, the Jacobian is the paper's
A and B (issue 12); with the real OCV curve the dVoc/dSOC coupling appears."""

from __future__ import annotations

import numpy as np
import pytest
import yaml

import model
from conftest import REPO
from model.core import subsystems
from model.core.statespace import EXTRA_OUTPUT_SIGNALS, STATES, UNIFIED_CONNECTIONS, UNIFIED_INPUTS, UNIFIED_OUTPUTS
from model.vehicle import Vehicle, kmh
from studies.settings import load_ocv


def _vehicle(name):
    doc = yaml.safe_load((REPO / "config" / "vehicles" / f"{name}.yaml").read_text())
    return Vehicle.from_mapping(doc["vehicle"]), doc


def _params(doc) -> model.Parameters:
    """The paper's battery at the pack's nominal voltage, the vehicle's DC-equivalent motor."""
    m = doc["motor"]
    return model.Parameters.paper().replace(Voc=float(doc["pack"]["V_nominal"]), Kt=m["Kt"], Kv=m["Kv"],
                                            Ra=m["Ra"], La=m["La"], Beq=0.0)


def _plant(p, veh, ocv=None, formulation="paper"):
    inputs = dict(UNIFIED_INPUTS)
    if ocv is not None:
        inputs.pop("Voc")
    parts = [subsystems.nonlinear_battery(p, formulation, ocv=ocv), subsystems.vehicle_drivetrain(p, veh)]
    return model.compose(parts, UNIFIED_CONNECTIONS, inputs, dict(UNIFIED_OUTPUTS, **EXTRA_OUTPUT_SIGNALS),
                         states=STATES)


@pytest.mark.parametrize("name", ["bolt", "model3"])
@pytest.mark.parametrize("formulation", ["paper", "thevenin"])
def test_jacobian_is_the_papers_model_with_the_mapped_parameters(name, formulation):
    veh, doc = _vehicle(name)
    shaft = veh.shaft(kmh(50.0))
    # the source voltage that holds 50 km/h on a level road with no inverter (Va = Vterm): the
    # steady current carries the road load, Voc = Kv wm0 + (Ra + Rs + Rth) ia0
    p0 = _params(doc)
    d, b = p0.drivetrain, p0.battery
    ia0 = shaft.T_load / d.Kt
    p = p0.replace(Voc=d.Kv * shaft.wm0 + (d.Ra + b.Rs + b.Rth) * ia0)
    plant = _plant(p, veh, formulation=formulation)
    u = np.array([p.battery.Voc, 0.0])
    x, _ = model.equilibrium(plant, u, {"SOC": 0.8})
    assert x[2] == pytest.approx(shaft.wm0, rel=1e-9) and x[1] == pytest.approx(ia0, rel=1e-9)
    lumped = p.replace(Jeq=shaft.Jeq, Beq=d.Beq + shaft.Beq)
    lti = model.unified(lumped, formulation)
    lin = model.linearize(plant, x, u)
    np.testing.assert_allclose(lin.A, lti.A, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(lin.B, lti.B, rtol=1e-12, atol=1e-12)
    # the paper's T_load input of the linear model at that point is the load's constant part T_0
    x_lin, _ = model.equilibrium(lti, np.array([p.battery.Voc, shaft.T_0]), {"SOC": 0.8})
    np.testing.assert_allclose(x_lin, x, rtol=1e-9)


def test_the_real_ocv_curve_moves_the_soc_pole(paper_params):
    veh, doc = _vehicle("bolt")
    p = _params(doc)
    cell = load_ocv(REPO / "data" / "ocv" / "chen2020_cell.csv")
    pack = model.OCVCurve(cell.soc, cell.volts, 96)           # 96 cell groups in series (the Bolt's 96s3p)
    plant = _plant(p, veh, ocv=pack)
    flat = _plant(p.replace(Voc=float(pack(0.5))), veh, ocv=model.OCVCurve.flat(float(pack(0.5))))
    x, _ = model.equilibrium(flat, np.array([0.0]), {"SOC": 0.5})   # the same point for both: Voc(0.5) either way
    np.testing.assert_allclose(plant.dynamics(0.0, x, np.array([0.0]))[:3], 0.0, atol=1e-9)
    lam = np.linalg.eigvals(model.linearize(plant, x, np.array([0.0])).A)
    lam_flat = np.linalg.eigvals(model.linearize(flat, x, np.array([0.0])).A)
    assert np.min(np.abs(lam_flat)) == 0.0                       # flat: the SOC pole at exactly 0
    soc_pole = lam[np.argmin(np.abs(lam))]
    assert -1e-3 < soc_pole.real < 0                             # off zero, slow (hours), stable
    # the others move little: the RC pole by ~2 % (the coupling feeds its row), the drivetrain pair by less
    assert np.sort(np.abs(lam))[1:] == pytest.approx(np.sort(np.abs(lam_flat))[1:], rel=0.05)
