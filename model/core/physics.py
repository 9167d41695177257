"""Energy declarations of a subsystem: its power flows and stored energies, written beside its equations.

A subsystem (:mod:`model.core.subsystems`) states, in its own signal names, every power that crosses
or is dissipated in it and every energy it stores, as a *bilinear form with constant
coefficients* in its signals (inputs, states, outputs)::

    P = sum_k c_k * s_a(k) * s_b(k)        e.g. the Rs loss  {("iL", "iL"): Rs}

That is exact for every linear system (each signal is then a linear function of the composed
system's ``z = [x; u]``, so each power is the quadratic form ``z^T Q z``: see :mod:`model.analysis.energy`)
and plain arithmetic on sampled signals for a nonlinear one.  A subsystem whose power is not a
bilinear form of its signals declares the extra output it needs (the nonlinear battery outputs
``OCV``).

Roles (how a term enters the energy balance ``sum(sources) = sum(sinks) + sum(d stores)``):

``source``  energy entering the whole system from outside (the ideal ``Voc``/``OCV`` source);
``sink``    energy leaving it or dissipated (Joule losses, friction, work against the load, the
            ``(Kv - Kt) ia wm`` coupling term);
``port``    power through a connection to another subsystem (the battery terminals ``Vterm iL``
            out of the battery, ``Va ia`` into the drivetrain).  ``port_input`` names the input
            whose connection makes the port internal: an internal port cancels against the other
            side of the connection and is reported, not balanced; a port whose input is left open
            (the battery driven by a current ``iL`` from outside) balances as a sink (power out,
            ``direction = +1``) or a source (power in, ``direction = -1``);
``info``    reported, never balanced (the electromagnetic power ``Kt ia wm``).

Stored energies are bilinear forms too (``Cth Vc^2 / 2``); the balance uses their change between
the end points.  Units: power W, energy J.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

__all__ = ["Form", "Term", "Physics", "ROLES"]

#: ``{(signal_a, signal_b): coefficient}``: the bilinear form ``sum c * s_a * s_b``.
Form = Mapping[tuple[str, str], float]
ROLES = ("source", "sink", "port", "info")


@dataclass(frozen=True)
class Term:
    """One power flow [W] of a subsystem, a bilinear form in its signals."""

    role: str
    form: Form
    doc: str = ""
    #: for ``role="port"``: the input that, once connected, makes the port internal
    port_input: str | None = None
    #: for ``role="port"``: +1 power out of the subsystem, -1 power into it
    direction: int = +1

    def __post_init__(self):
        if self.role not in ROLES:
            raise ValueError(f"role = {self.role!r}: must be one of {ROLES}")
        if self.role == "port" and (self.port_input is None or self.direction not in (-1, 1)):
            raise ValueError("a port term needs port_input and direction = +1 or -1")


@dataclass(frozen=True)
class Physics:
    """What a (sub)system declares about its energy, in signal names.

    For a single subsystem the names are its own signal names; after composition
    (:func:`model.core.compose.compose`) they are qualified by the subsystem (``battery.iL``), and
    ``terms``/``stores`` keys stay the short names (``Rs``, ``Cth``) unless two subsystems use the
    same one (then ``battery.Rs``).

    ``conditioning``: pairs ``(state, input)`` meaning the state sits near the input's value
    (the paper's node voltage ``Vc`` near ``Voc``); the exact LTI energy integrals then use
    ``input - state`` as a coordinate, so no power is a difference of two large numbers.
    ``charge``: ``(current signal, capacity [C], SOC state)`` for the charge balance
    ``SOC(t) - SOC(0) = -int(current dt) / capacity``.
    """

    terms: Mapping[str, Term] = field(default_factory=dict)
    stores: Mapping[str, Form] = field(default_factory=dict)
    conditioning: tuple[tuple[str, str], ...] = ()
    charge: tuple[str, float, str] | None = None
    #: composed systems only: the connected (internal) inputs, qualified
    connected: frozenset[str] = frozenset()

    def qualified(self, prefix: str) -> "Physics":
        """The same declarations with every signal name prefixed ``prefix.``."""
        q = lambda s: f"{prefix}.{s}"
        qf = lambda form: {(q(a), q(b)): c for (a, b), c in form.items()}
        terms = {k: Term(t.role, qf(t.form), t.doc, q(t.port_input) if t.port_input else None, t.direction)
                 for k, t in self.terms.items()}
        return Physics(terms=terms, stores={k: qf(f) for k, f in self.stores.items()},
                       conditioning=tuple((q(a), q(b)) for a, b in self.conditioning),
                       charge=(q(self.charge[0]), self.charge[1], q(self.charge[2])) if self.charge else None)

    def balance_roles(self) -> dict[str, int]:
        """``{term: +1 source, -1 sink, 0 not balanced}`` given which inputs are connected."""
        out = {}
        for name, t in self.terms.items():
            if t.role == "source":
                out[name] = +1
            elif t.role == "sink":
                out[name] = -1
            elif t.role == "port" and t.port_input not in self.connected:
                out[name] = -t.direction          # open port: out = sink, in = source
            else:
                out[name] = 0
        return out
