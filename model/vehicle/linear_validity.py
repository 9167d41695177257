"""The nonlinear vehicle plant in the paper's topology, its linearisation, and where the linear model holds (issue 12).

The plant (:func:`vehicle_plant`) is the paper's Fig. 3 with its two parts made nonlinear:
:func:`model.core.subsystems.nonlinear_battery` (``Voc = ocv(SOC)``, a pack OCV curve) and
:func:`model.core.subsystems.vehicle_drivetrain` (the vehicle's road load: drag quadratic in speed,
rolling resistance, grade, transmission efficiency), joined as the paper joins them:
``Va = Vterm``, ``iL = ia`` (no inverter).  States ``[Vc, ia, wm, SOC]`` (the paper's), input
``T_load`` [N m] (a torque at the shaft beyond the road load) and, with ``ocv=None``, ``Voc`` [V]
first; outputs ``Vc, ia, wm, SOC, Vterm, Te`` (SI units: V, A, rad/s, 1, V, N m).  The road load is
the drive cycles' (:class:`model.vehicle.plant.SmoothedRoad`, :data:`V_EPS`): the vehicle's, with the
rolling resistance's sign smoothed through a standstill.

Operating points (:func:`operating_point`).  With ``Va = Vterm`` the speed is set by the battery
voltage: holding a speed ``v0`` under a load needs ``Voc0 = Kv wm0 + (Ra + Rs + Rth) ia0`` with
``ia0 = (Beq wm0 + T_road(wm0) + T_load) / Kt`` (``wm0 = G v0 / r``; the equilibrium of both
formulations, ``Vterm = Voc - (Rs + Rth) ia``).  The pack's real OCV (94 Chen2020 cells in series
for the Bolt, ~350 V) would drive the vehicle at ~140 km/h through the paper's direct connection,
so at each point the pack curve is *scaled* to pass through ``Voc0`` at ``SOC0``
(:func:`scaled_curve`): its shape, i.e. its relative slope ``(dVoc/dSOC) / Voc``, is the pack's,
its level the one the paper's topology needs (as if the pack had ``Voc0 / cell(SOC0)`` cells in
series).  Judgement call: the alternative, the real pack behind a converter of fixed ratio
``d``, is the same model with ``Rs``, ``Rth``, ``Cth``, ``Qnom`` referred to the motor side (by
``d^2``, ``d^2``, ``1/d^2``, ``1/d``), which is no longer the paper's Fig. 3; ``Qnom`` (a series
string's charge) is the pack's either way.

Linearisation.  :func:`model.linearize` (complex step) at the operating point.  With a flat OCV
(``ocv=None``) the Jacobian is the paper's ``A``, ``B`` (:func:`model.unified`) with the mapped
lumped parameters :func:`lumped` (``Jeq = vehicle.Jeq``, ``Beq = Beq + dT_road/dwm``; the
constant part of the road load is the ``T_load`` input's offset).  With the real curve the one new
entry is in the SOC column: ``dVc/dt`` against ``SOC``, ``(dVoc/dSOC) / (Rth Cth)`` (paper
formulation), or ``dia/dt`` against ``SOC``, ``(dVoc/dSOC) / La`` (thevenin: ``Voc`` reaches ``Va``
through ``Vterm``): the coupling that moves the SOC pole off zero.

Quasi-static SOC pole (:func:`quasi_static_soc_pole`).  The SOC mode is 50 to 2500 times slower than
the next (the ``Rth Cth`` pole, 1/200 s) at the study's points, so the other states sit at their equilibrium for the current ``Voc``:
in steady state ``Voc = (Rs + Rth + Ra) i + Kv wm`` and ``Kt i = B wm + T_0`` (``B`` = the load
torque's slope ``Beq + dT_road/dwm``), hence ``di/dVoc = 1 / R_dc`` with the DC resistance the
battery's EMF sees::

    R_dc = Rs + Rth + Ra + Kt Kv / B

(``Kt Kv / B``: the viscous load seen through the motor as a resistance; a load torque with no
slope, ``B = 0``, draws a current independent of the voltage and leaves the pole at 0).  Then
``dSOC/dt = -i/Qnom`` with ``di = (dVoc/dSOC) dSOC / R_dc`` gives::

    lambda_SOC ~= -(dVoc/dSOC) / (Qnom R_dc),     tau_SOC = -1 / lambda_SOC

with a relative error of the order of ``|lambda_SOC / lambda_RC|`` (singular perturbation):
``tests/test_linear_validity.py`` checks it against the eigenvalue.

Validity (:func:`compare`).  The linear model is the *affine* linearisation
``dx/dt = f(x0, u0) + A dx + B du``: at an operating point the SOC drifts (``-i0/Qnom``), and a
linear model without that drift would be wrong by the drift alone; it is simulated exactly
(:func:`model.simulate`, zero-order hold, the drift as a constant extra input ``drift`` = 1),
the nonlinear plant by :func:`model.simulate`'s stiff integrator (:data:`METHOD` = LSODA,
``rtol = atol =`` :data:`RTOL` = 1e-9 on the deviation).  The error of
a signal ``y`` over a response is::

    error = max_t |y_lin(t) - y_nl(t)| / max_t |y_nl(t) - y_nl(0)|

the worst deviation relative to the nonlinear response's own excursion (the signal's whole
change, so a small error on a large excursion reads small; a signal that hardly moves reads
large).  For a smooth nonlinearity the absolute deviation is of second order in the size of the
excursion, so this relative error goes to 0 linearly with it (``tests/test_linear_validity.py``).
Thresholds (:func:`first_above`): the smallest tested size whose error exceeds 1 % (5 %); none
(NaN) when no tested size does.  The error need not be monotone in the size (the OCV curve has
knees), so a size above the threshold can be followed by one below it.
"""

from __future__ import annotations

import numpy as np

from ..core.compose import compose
from ..core.ocv import OCVCurve
from ..core.parameters import Parameters
from .plant import ScalarOCV, SmoothedRoad
from ..core.equilibria import equilibrium, linearize
from ..core.simulate import Simulation, simulate
from ..core.system import System, linear
from ..core.statespace import EXTRA_OUTPUT_SIGNALS, STATES, UNIFIED_CONNECTIONS, UNIFIED_INPUTS, UNIFIED_OUTPUTS, unified
from ..core.subsystems import nonlinear_battery, vehicle_drivetrain
from .road import Vehicle

__all__ = ["vehicle_plant", "holding_voltage", "scaled_curve", "lumped", "operating_point",
           "quasi_static_soc_pole", "affine", "compare", "first_above", "OUTPUTS", "SIGNALS", "RTOL", "METHOD", "V_EPS"]

#: outputs of :func:`vehicle_plant`
OUTPUTS = ["Vc", "ia", "wm", "SOC", "Vterm", "Te"]
#: the signals whose errors :func:`compare` reports
SIGNALS = ("ia", "wm", "Vterm", "SOC", "Vc")
#: the rolling-resistance smoothing speed [m/s] of the road load (:class:`model.vehicle.plant.SmoothedRoad`)
V_EPS = 0.02
#: the nonlinear integrator (:func:`model.simulate`'s ``method``) and its tolerance (relative and
#: absolute, on the deviation from the start): LSODA, stiff where the plant is (BDF) and Adams where
#: it is not; on these runs 2-5x faster than Radau at the same tolerance, and its errors agree
#: with Radau's at 1e-10 to 1e-5 of themselves (``tests/test_linear_validity.py``)
METHOD, RTOL = "LSODA", 1e-9


def _road(vehicle, v_eps):
    return vehicle if v_eps is None or isinstance(vehicle, SmoothedRoad) else SmoothedRoad(vehicle, v_eps)


def vehicle_plant(p: Parameters, vehicle: Vehicle, ocv=None, formulation: str = "paper",
                  v_eps: float | None = V_EPS) -> System:
    """The plant of the module docstring, composed by :func:`model.compose` in the unified model's
    wiring: :func:`model.core.subsystems.nonlinear_battery` and :func:`model.core.subsystems.vehicle_drivetrain`
    with ``Va = Vterm`` and ``iL = ia``.  ``ocv``: ``None`` (input ``Voc``) or a curve
    (:class:`model.OCVCurve`).  ``v_eps``: the road load of :class:`model.vehicle.plant.SmoothedRoad` (the
    drive cycles' plant: the rolling resistance's sign is ``tanh(v / v_eps)``, identical to the
    step in floating point above ~0.4 m/s, and smooth through a standstill); ``None``: the
    :class:`model.vehicle.Vehicle`'s own step (same numbers above standstill, 2x slower per call)."""
    ocv_f = None if ocv is None else (ocv if isinstance(ocv, ScalarOCV) else ScalarOCV(ocv))
    inputs = dict(UNIFIED_INPUTS)
    if ocv_f is not None:
        inputs.pop("Voc")
    parts = [nonlinear_battery(p, formulation, ocv=ocv_f), vehicle_drivetrain(p, _road(vehicle, v_eps))]
    return compose(parts, UNIFIED_CONNECTIONS, inputs, dict(UNIFIED_OUTPUTS, **EXTRA_OUTPUT_SIGNALS), states=STATES,
                   name="vehicle_plant")


def holding_voltage(p: Parameters, vehicle: Vehicle, v0: float, T_load: float = 0.0) -> tuple[float, float, float]:
    """``(Voc0, ia0, wm0)``: the open-circuit voltage that holds the speed ``v0`` [m/s] under the
    extra shaft torque ``T_load`` [N m] with ``Va = Vterm`` (module docstring), and its equilibrium
    current and motor speed."""
    d, b = p.drivetrain, p.battery
    wm0 = float(vehicle.motor_speed(v0))
    ia0 = (d.Beq * wm0 + float(vehicle.load_torque(v0)) + T_load) / d.Kt
    return d.Kv * wm0 + (d.Ra + b.Rs + b.Rth) * ia0, ia0, wm0


def scaled_curve(pack: OCVCurve, soc0: float, volts: float) -> OCVCurve:
    """``pack`` scaled to pass through ``volts`` at ``soc0``: the same relative shape (module docstring)."""
    k = volts / float(pack(soc0))
    return OCVCurve(pack.soc, pack.volts * pack.cells_series * k, 1, name=f"{pack.name} x {k:.4f}")


def lumped(p: Parameters, vehicle: Vehicle, v0: float) -> Parameters:
    """The paper's lumped parameters at ``v0``: ``Jeq = vehicle.Jeq``, ``Beq = Beq + dT_road/dwm``
    (:meth:`model.vehicle.Vehicle.shaft`)."""
    shaft = vehicle.shaft(v0)
    return p.replace(Jeq=shaft.Jeq, Beq=p.drivetrain.Beq + shaft.Beq)


def operating_point(p: Parameters, vehicle: Vehicle, pack: OCVCurve, v0: float, soc0: float, T_load: float = 0.0,
                    formulation: str = "paper") -> dict:
    """The plant at ``(v0, soc0, T_load)`` with a flat and with the (scaled) real OCV curve.

    Returns ``p`` (with ``Voc = Voc0``), ``curve`` (the scaled pack curve), ``flat`` / ``real``
    (the plants: inputs ``[Voc, T_load]`` / ``[T_load]``), ``x0`` (the equilibrium, SOC held at
    ``soc0``), ``u_flat``, ``u_real``, ``lin_flat``, ``lin_real`` (their linearisations) and
    ``paper`` (:func:`model.unified` with :func:`lumped`)."""
    Voc0, ia0, wm0 = holding_voltage(p, vehicle, v0, T_load)
    pv = p.replace(Voc=Voc0)
    curve = scaled_curve(pack, soc0, Voc0)
    flat = vehicle_plant(pv, vehicle, None, formulation)
    real = vehicle_plant(pv, vehicle, curve, formulation)
    u_flat, u_real = np.array([Voc0, T_load]), np.array([T_load])
    x0, _ = equilibrium(flat, u_flat, {"SOC": soc0})
    return {"p": pv, "curve": curve, "flat": flat, "real": real, "x0": x0, "u_flat": u_flat, "u_real": u_real,
            "ia0": ia0, "wm0": wm0, "lin_flat": linearize(flat, x0, u_flat), "lin_real": linearize(real, x0, u_real),
            "paper": unified(lumped(pv, vehicle, v0), formulation)}


def quasi_static_soc_pole(p: Parameters, vehicle: Vehicle, v0: float, slope: float) -> tuple[float, float]:
    """``(lambda_SOC, R_dc)``: the quasi-static SOC pole [1/s] for the OCV slope ``slope`` =
    ``dVoc/dSOC`` [V] at ``v0`` [m/s], and the DC resistance [Ohm] it uses (module docstring)."""
    d, b = p.drivetrain, p.battery
    B = d.Beq + vehicle.shaft(v0).Beq
    R_dc = b.Rs + b.Rth + d.Ra + (d.Kt * d.Kv / B if B > 0 else np.inf)
    return -slope / (b.Qnom * R_dc), R_dc


def affine(sys, x0, u0) -> tuple[System, np.ndarray]:
    """``(lin, y0)``: the affine linearisation of ``sys`` at ``(x0, u0)`` as a linear ``System`` in
    deviation variables with one extra input ``drift`` (held at 1: ``f(x0, u0)``), and ``y0`` the
    outputs at the point."""
    lin = linearize(sys, x0, u0)
    f0 = np.asarray(sys.dynamics(0.0, x0, u0), float)
    B = np.hstack([np.asarray(lin.B), f0[:, None]])
    D = np.hstack([np.asarray(lin.D), np.zeros((lin.noutputs, 1))])
    out = linear(lin.A, B, lin.C, D, states=lin.state_labels, inputs=lin.input_labels + ["drift"],
                 outputs=lin.output_labels, name=f"{sys.name}_affine", physics=lin.physics, info=lin.info)
    return out, np.asarray(sys.output(0.0, x0, u0), float)


def compare(sys, x0, u0, t, u, ends=None, signals=SIGNALS, rtol: float = RTOL, method: str = METHOD,
            nl: Simulation | None = None) -> tuple[list[dict], Simulation, np.ndarray]:
    """Linear (affine, exact ZOH) against nonlinear (``method``, ``rtol``) responses of ``sys`` from ``(x0, u0)``
    to the inputs ``u`` (absolute, shape ``(len(t), n_inputs)``) on ``t``.

    ``ends``: sample indices; each gives the error over ``t[:end + 1]`` (default: the whole run).
    Returns ``(rows, nonlinear simulation, linear outputs)`` with one row per end and signal:
    ``signal``, ``end``, ``max_abs_error`` (in the signal's unit), ``excursion``
    (``max |y_nl - y_nl(0)|``) and ``error_rel`` (their ratio; module docstring).  ``nl``: the
    nonlinear run on ``t``, ``u``, if already simulated."""
    t = np.asarray(t, float)
    u = np.asarray(u, float).reshape(t.size, -1)
    if nl is None:
        nl = simulate(sys, t, u, x0, method=method, rtol=rtol, atol=rtol)
    lin, y0 = affine(sys, x0, u0)
    du = np.hstack([u - np.asarray(u0, float)[None, :], np.ones((t.size, 1))])
    ls = simulate(lin, t, du, np.zeros(lin.nstates))
    names = list(sys.output_labels)
    y_lin = y0[None, :] + ls.y
    rows = []
    for end in ([t.size - 1] if ends is None else ends):
        for s in signals:
            j = names.index(s)
            ynl, yl = nl.y[:end + 1, j], y_lin[:end + 1, j]
            err = float(np.max(np.abs(yl - ynl)))
            exc = float(np.max(np.abs(ynl - ynl[0])))
            rows.append({"signal": s, "end": int(end), "max_abs_error": err, "excursion": exc,
                         "error_rel": err / exc if exc > 0 else float("nan")})
    return rows, nl, y_lin


def first_above(sizes, errors, level: float) -> float:
    """The smallest of ``sizes`` whose error exceeds ``level``; NaN when none does."""
    sizes, errors = np.asarray(sizes, float), np.asarray(errors, float)
    over = sizes[errors > level]
    return float(over.min()) if over.size else float("nan")
