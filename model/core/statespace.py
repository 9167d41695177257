"""The paper's state-space models, each the composition of the subsystems of :mod:`model.core.subsystems`.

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

import functools

import control as ct
import numpy as np

from . import subsystems
from .subsystems import FORMULATIONS, check_formulation
from .compose import compose
from .system import System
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
SIGNAL_UNITS = {"Vc": "V", "ia": "A", "wm": "rad/s", "SOC": "1", "Voc": "V", "T_load": "N m",
                "Vterm": "V", "Te": "N m", "iL": "A", "Va": "V", "OCV": "V"}


#: the unified model's wiring: the motor is fed by the battery terminals, the battery carries ia
UNIFIED_CONNECTIONS = (("drivetrain.Va", "battery.Vterm"), ("battery.iL", "drivetrain.ia"))
UNIFIED_INPUTS = {"Voc": "battery.Voc", "T_load": "drivetrain.T_load"}
UNIFIED_OUTPUTS = {"Vc": "battery.Vc", "ia": "drivetrain.ia", "wm": "drivetrain.wm", "SOC": "battery.SOC"}
EXTRA_OUTPUT_SIGNALS = {"Vterm": "battery.Vterm", "Te": "drivetrain.Te"}


@functools.lru_cache(maxsize=256)
def _unified(p: Parameters, formulation: str, extended: bool) -> System:
    check_formulation(formulation)
    outputs = dict(UNIFIED_OUTPUTS, **(EXTRA_OUTPUT_SIGNALS if extended else {}))
    return compose([subsystems.battery(p, formulation), subsystems.drivetrain(p)], UNIFIED_CONNECTIONS,
                   UNIFIED_INPUTS, outputs, states=STATES, name=f"unified_{formulation}")


def _copy(sys: System, name: str | None = None, **info) -> System:
    """A fresh ``StateSpace`` inside (callers may keep or alter it), the composition's declarations kept."""
    fresh = ct.ss(sys.A, sys.B, sys.C, sys.D, states=sys.state_labels, inputs=sys.input_labels,
                  outputs=sys.output_labels, name=name or sys.name)
    return sys.replace(ct=fresh, info_update=info)


def unified(p: Parameters, formulation: str = "paper", extended: bool = False) -> System:
    """The unified 4th-order model: :func:`model.core.subsystems.battery` and :func:`model.core.subsystems.drivetrain`
    joined by ``Va = Vterm`` and ``iL = ia`` (:func:`model.core.compose.compose`).

    States ``STATES``, inputs ``INPUTS``.  Outputs are the four states (``C = I``, ``D = 0``, as in
    the paper); with ``extended=True`` also ``Vterm`` [V] and the electromagnetic torque
    ``Te = Kt ia`` [N m].  Battery and mechanical *power* are products of signals, not linear
    outputs: see :mod:`model.analysis.energy`, which reads the subsystems' declarations (``sys.physics``).
    """
    return _copy(_unified(p, formulation, bool(extended)), formulation=formulation)


def unified_matrices(p: Parameters, formulation: str = "paper") -> tuple[np.ndarray, np.ndarray]:
    """A (4x4) and B (4x2) of the unified model, states ``STATES``, inputs ``INPUTS``."""
    sys = _unified(p, formulation, False)
    return np.array(sys.A, float), np.array(sys.B, float)


def terminal_voltage_row(p: Parameters, formulation: str = "paper") -> tuple[np.ndarray, np.ndarray]:
    """``Vterm = c @ x + d @ u``: the battery terminal voltage (= motor voltage ``Va``)."""
    sys = _unified(p, formulation, True)
    i = list(sys.output_labels).index("Vterm")
    return np.array(sys.C[i], float).ravel(), np.array(sys.D[i], float).ravel()


@functools.lru_cache(maxsize=256)
def _drivetrain_only(p: Parameters, include_Rs: bool) -> System:
    return compose([subsystems.source(p, include_Rs), subsystems.drivetrain(p)],
                   [("drivetrain.Va", "source.Vterm"), ("source.iL", "drivetrain.ia")],
                   {"Voc": "source.Voc", "T_load": "drivetrain.T_load"},
                   {"ia": "drivetrain.ia", "wm": "drivetrain.wm"}, states=["ia", "wm"],
                   name="drivetrain_with_Rs" if include_Rs else "drivetrain_only")


def drivetrain_only(p: Parameters, include_Rs: bool = False) -> System:
    """The two-state drivetrain of Section 4.3.1 fed by an ideal voltage source: the same
    :func:`model.core.subsystems.drivetrain` as in :func:`unified`, joined to :func:`model.core.subsystems.source`.

    States ``[ia, wm]``; inputs ``[Voc, T_load]``: with an ideal source the motor voltage ``Va``
    equals ``Voc``, so the input carries the unified model's name and channels compare directly.
    ``include_Rs=True`` keeps the battery's series resistance in the armature loop (a "stiff
    battery" with no RC dynamics): the middle step between the drivetrain-only and the unified
    model, used to attribute each pole shift to a battery element.
    """
    return _copy(_drivetrain_only(p, bool(include_Rs)))


def battery_only(p: Parameters, formulation: str = "paper") -> System:
    """Thevenin battery with SOC (Section 4.3.2) driven by a load current ``iL`` [A]:
    :func:`model.core.subsystems.battery` on its own (named ``battery_<formulation>``).

    States ``[Vc, SOC]``, inputs ``[Voc, iL]``, outputs ``[Vc, SOC, Vterm]``.
    """
    return _copy(subsystems.battery(p, formulation), name=f"battery_{formulation}")


def initial_state_vector(p: Parameters, formulation: str = "paper") -> np.ndarray:
    """The configured initial state as a vector for ``formulation``.

    ``initial_state`` is given in the paper's convention (``Vc0 = Voc`` is a battery at rest).
    The Thevenin formulation's ``Vc`` is the RC-pair voltage, ``Voc - Vc_paper``, so the same
    physical state maps to ``Vc = Voc - Vc0`` there.
    """
    check_formulation(formulation)
    s = p.initial_state
    vc = s.Vc if formulation == "paper" else p.battery.Voc - s.Vc
    return np.array([vc, s.ia, s.wm, s.SOC])


def node_voltage(Vc, Voc, formulation: str = "paper"):
    """The battery's internal node voltage [V] (the physically comparable "capacitor voltage").

    In the paper's formulation the state ``Vc`` *is* the node voltage; in the Thevenin one ``Vc`` is
    the RC-pair voltage and the node sits at ``Voc - Vc``.  Works on scalars and arrays (e.g.
    ``node_voltage(sim["Vc"], sim["Voc"], f)``).
    """
    check_formulation(formulation)
    return Vc if formulation == "paper" else Voc - Vc
