"""The paper's state-space models: the one place that owns every matrix.

State ``x = [Vc, ia, wm, SOC]`` (V, A, rad/s, 1), input ``u = [Voc, T_load]`` (V, N m).

Two formulations of the unified model (derivation in ``docs/model.md``):

``"paper"``  (paper Section 5.3, Figure 3, reproduced exactly)
    Cth dVc/dt = (Voc - Vc)/Rth - ia
    La  dia/dt = Vc - (Ra + Rs) ia - Kv wm
    Jeq dwm/dt = Kt ia - Beq wm - T_load
        dSOC/dt = -ia / Qnom
    Here ``Vc`` is the voltage of a capacitor from an internal node to ground, fed from ``Voc``
    through ``Rth``; the terminal voltage is ``Vterm = Vc - Rs ia``.  ``Voc`` reaches the motor
    only through the ``dVc/dt`` equation, i.e. low-pass filtered by ``Rth Cth``.

``"thevenin"``  (the series Thevenin circuit: Voc, Rs and one Rth || Cth pair in series)
    Cth dVc/dt = ia - Vc/Rth
    La  dia/dt = Voc - Vc - (Ra + Rs) ia - Kv wm
    Jeq dwm/dt = Kt ia - Beq wm - T_load
        dSOC/dt = -ia / Qnom
    Here ``Vc`` is the voltage across the RC pair (polarisation, positive while discharging) and
    ``Vterm = Voc - Vc - Rs ia``: a change of ``Voc`` reaches the terminals at once.

For constant ``Voc`` the two are the same circuit seen through the change of variable
``Vc_paper = Voc - Vc_thevenin`` (same A up to that similarity, same poles, same ``ia``, ``wm``,
``SOC``, ``Vterm``); they differ whenever ``Voc`` varies (e.g. the ``Voc -> wm`` Bode plot).
"""

from __future__ import annotations

import control as ct
import numpy as np

from .parameters import Parameters

__all__ = [
    "STATES", "INPUTS", "EXTRA_OUTPUTS", "FORMULATIONS", "SIGNAL_UNITS",
    "unified_matrices", "unified", "drivetrain_only", "battery_only",
    "initial_state_vector", "terminal_voltage_row", "node_voltage",
]

STATES = ("Vc", "ia", "wm", "SOC")
INPUTS = ("Voc", "T_load")
#: Linear outputs added by ``extended=True``: terminal voltage and electromagnetic torque.
EXTRA_OUTPUTS = ("Vterm", "Te")
FORMULATIONS = ("paper", "thevenin")
SIGNAL_UNITS = {"Vc": "V", "ia": "A", "wm": "rad/s", "SOC": "1", "Voc": "V", "T_load": "N m",
                "Vterm": "V", "Te": "N m", "iL": "A", "Va": "V"}


def _check_formulation(formulation: str) -> None:
    if formulation not in FORMULATIONS:
        raise ValueError(f"formulation = {formulation!r}: must be one of {list(FORMULATIONS)}")


def unified_matrices(p: Parameters, formulation: str = "paper") -> tuple[np.ndarray, np.ndarray]:
    """A (4x4) and B (4x2) of the unified model, states ``STATES``, inputs ``INPUTS``."""
    _check_formulation(formulation)
    b, d = p.battery, p.drivetrain
    tau_th = b.Rth * b.Cth
    if formulation == "paper":
        A = np.array([
            [-1.0 / tau_th, -1.0 / b.Cth, 0.0, 0.0],
            [1.0 / d.La, -(d.Ra + b.Rs) / d.La, -d.Kv / d.La, 0.0],
            [0.0, d.Kt / d.Jeq, -d.Beq / d.Jeq, 0.0],
            [0.0, -1.0 / b.Qnom, 0.0, 0.0],
        ])
        B = np.array([
            [1.0 / tau_th, 0.0],
            [0.0, 0.0],
            [0.0, -1.0 / d.Jeq],
            [0.0, 0.0],
        ])
    else:
        A = np.array([
            [-1.0 / tau_th, 1.0 / b.Cth, 0.0, 0.0],
            [-1.0 / d.La, -(d.Ra + b.Rs) / d.La, -d.Kv / d.La, 0.0],
            [0.0, d.Kt / d.Jeq, -d.Beq / d.Jeq, 0.0],
            [0.0, -1.0 / b.Qnom, 0.0, 0.0],
        ])
        B = np.array([
            [0.0, 0.0],
            [1.0 / d.La, 0.0],
            [0.0, -1.0 / d.Jeq],
            [0.0, 0.0],
        ])
    return A, B


def terminal_voltage_row(p: Parameters, formulation: str = "paper") -> tuple[np.ndarray, np.ndarray]:
    """``Vterm = c @ x + d @ u``: the battery terminal voltage (= motor voltage ``Va``)."""
    _check_formulation(formulation)
    Rs = p.battery.Rs
    if formulation == "paper":
        return np.array([1.0, -Rs, 0.0, 0.0]), np.array([0.0, 0.0])
    return np.array([-1.0, -Rs, 0.0, 0.0]), np.array([1.0, 0.0])


def unified(p: Parameters, formulation: str = "paper", extended: bool = False) -> ct.StateSpace:
    """The unified 4th-order model as a named ``StateSpace``.

    Outputs are the four states (``C = I``, ``D = 0``, as in the paper); with ``extended=True``
    also ``Vterm`` [V] and the electromagnetic torque ``Te = Kt ia`` [N m].  Battery and
    mechanical *power* are products of signals, not linear outputs: see :mod:`model.energy`.
    """
    A, B = unified_matrices(p, formulation)
    C, D = np.eye(4), np.zeros((4, 2))
    outputs = list(STATES)
    if extended:
        c_vt, d_vt = terminal_voltage_row(p, formulation)
        c_te = np.array([0.0, p.drivetrain.Kt, 0.0, 0.0])
        C = np.vstack([C, c_vt, c_te])
        D = np.vstack([D, d_vt, np.zeros(2)])
        outputs += list(EXTRA_OUTPUTS)
    return ct.ss(A, B, C, D, states=list(STATES), inputs=list(INPUTS), outputs=outputs,
                 name=f"unified_{formulation}")


def drivetrain_only(p: Parameters, include_Rs: bool = False) -> ct.StateSpace:
    """The two-state drivetrain of Section 4.3.1 fed by an ideal voltage source.

    States ``[ia, wm]``; inputs ``[Voc, T_load]``: with an ideal source the motor voltage ``Va``
    equals ``Voc``, so the input carries the unified model's name and channels compare directly.
    ``include_Rs=True`` keeps the battery's series resistance in the armature loop (a "stiff
    battery" with no RC dynamics): the middle step between the drivetrain-only and the unified
    model, used to attribute each pole shift to a battery element.
    """
    b, d = p.battery, p.drivetrain
    R = d.Ra + (b.Rs if include_Rs else 0.0)
    A = np.array([[-R / d.La, -d.Kv / d.La], [d.Kt / d.Jeq, -d.Beq / d.Jeq]])
    B = np.array([[1.0 / d.La, 0.0], [0.0, -1.0 / d.Jeq]])
    return ct.ss(A, B, np.eye(2), np.zeros((2, 2)), states=["ia", "wm"], inputs=list(INPUTS),
                 outputs=["ia", "wm"], name="drivetrain_with_Rs" if include_Rs else "drivetrain_only")


def battery_only(p: Parameters, formulation: str = "paper") -> ct.StateSpace:
    """Thevenin battery with SOC (Section 4.3.2) driven by a load current ``iL`` [A].

    States ``[Vc, SOC]``, inputs ``[Voc, iL]``, outputs ``[Vc, SOC, Vterm]``.
    """
    _check_formulation(formulation)
    b = p.battery
    tau_th = b.Rth * b.Cth
    if formulation == "paper":
        A = np.array([[-1.0 / tau_th, 0.0], [0.0, 0.0]])
        B = np.array([[1.0 / tau_th, -1.0 / b.Cth], [0.0, -1.0 / b.Qnom]])
        c_vt, d_vt = [1.0, 0.0], [0.0, -b.Rs]
    else:
        A = np.array([[-1.0 / tau_th, 0.0], [0.0, 0.0]])
        B = np.array([[0.0, 1.0 / b.Cth], [0.0, -1.0 / b.Qnom]])
        c_vt, d_vt = [-1.0, 0.0], [1.0, -b.Rs]
    C = np.array([[1.0, 0.0], [0.0, 1.0], c_vt])
    D = np.array([[0.0, 0.0], [0.0, 0.0], d_vt])
    return ct.ss(A, B, C, D, states=["Vc", "SOC"], inputs=["Voc", "iL"],
                 outputs=["Vc", "SOC", "Vterm"], name=f"battery_{formulation}")


def initial_state_vector(p: Parameters, formulation: str = "paper") -> np.ndarray:
    """The configured initial state as a vector for ``formulation``.

    ``initial_state`` is given in the paper's convention (``Vc0 = Voc`` is a battery at rest).
    The Thevenin formulation's ``Vc`` is the RC-pair voltage, ``Voc - Vc_paper``, so the same
    physical state maps to ``Vc = Voc - Vc0`` there.
    """
    _check_formulation(formulation)
    s = p.initial_state
    vc = s.Vc if formulation == "paper" else p.battery.Voc - s.Vc
    return np.array([vc, s.ia, s.wm, s.SOC])


def node_voltage(Vc, Voc, formulation: str = "paper"):
    """The battery's internal node voltage [V] (the physically comparable "capacitor voltage").

    In the paper's formulation the state ``Vc`` *is* the node voltage; in the Thevenin one ``Vc`` is
    the RC-pair voltage and the node sits at ``Voc - Vc``.  Works on scalars and arrays (e.g.
    ``node_voltage(sim["Vc"], sim["Voc"], f)``).
    """
    _check_formulation(formulation)
    return Vc if formulation == "paper" else Voc - Vc
