"""Parameters of the unified EV powertrain model (paper Section 5.3), typed, immutable and validated.

Every physical quantity of the project is defined here once, with its SI unit:

Battery (Thevenin equivalent circuit, Section 4.3.2)
    Voc      open-circuit voltage at the operating point            [V]
    Rs       series (ohmic) resistance                             [Ohm]
    Rth      Thevenin (polarisation) resistance                    [Ohm]
    Cth      Thevenin (polarisation) capacitance                   [F]
    Qnom_Ah  nominal capacity                                      [Ah]  (Qnom = 3600 * Qnom_Ah [C])

Drivetrain (DC-equivalent PMSM + gearbox + vehicle, Section 4.3.1)
    Ra       armature resistance                                   [Ohm]
    La       armature inductance                                   [H]
    Kt       torque constant                                       [N m / A]
    Kv       back-EMF constant                                     [V s / rad]
    Jeq      equivalent inertia referred to the motor shaft        [kg m^2]
    Beq      equivalent viscous friction referred to the shaft     [N m s / rad]

Initial state (x = [Vc, ia, wm, SOC], paper convention)
    Vc       Thevenin capacitor voltage                            [V]
    ia       armature current                                      [A]
    wm       motor angular speed                                   [rad/s]
    SOC      state of charge                                       [-], in [0, 1]

Validation rules (a judgement call, documented in docs/model.md):
- every value is a real number (int or float, not bool, not a string) and finite;
- strictly positive: Voc, Rth, Cth, Qnom_Ah, La, Kt, Kv, Jeq.  ``Rth`` divides in both
  formulations (1/(Rth*Cth)), ``La``, ``Jeq``, ``Cth``, ``Qnom_Ah`` are denominators, and a zero
  ``Kt``/``Kv`` decouples the motor from the shaft, which is not a motor;
- non-negative: Rs, Ra, Beq.  Zero leaves every matrix finite and the model well posed
  (a lossless element);
- ``SOC`` in [0, 1]; ``Vc``, ``ia``, ``wm`` any finite value.
A violation raises :class:`ParameterError` naming the key, the value and the rule; unknown keys
get a "did you mean" suggestion.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any

__all__ = ["ParameterError", "ParameterWarning", "Battery", "Drivetrain", "InitialState", "Parameters", "UNITS", "PAPER",
           "check_value", "show_value", "PLAUSIBLE"]

#: SI unit of every parameter and state, by symbol.
UNITS: dict[str, str] = {
    "Voc": "V", "Rs": "Ohm", "Rth": "Ohm", "Cth": "F", "Qnom_Ah": "Ah", "Qnom": "C",
    "Ra": "Ohm", "La": "H", "Kt": "N m/A", "Kv": "V s/rad", "Jeq": "kg m^2", "Beq": "N m s/rad",
    "Vc": "V", "ia": "A", "wm": "rad/s", "SOC": "1",
}


def show_value(value: Any) -> str:
    """A value as an error or warning message prints it: the one formatter of the project's messages.

    Numbers print as Python numbers (``50.0``, ``3``, ``nan``), numpy scalars included (their repr
    is ``np.float64(50.0)``), and numpy arrays, lists, tuples and mappings element by element;
    strings keep their quotes (``'1.5'``: text that looks like a number shows that it is text);
    anything else prints as its repr.
    """
    import numbers

    if hasattr(value, "tolist") and hasattr(value, "dtype"):      # numpy scalar or array
        value = value.tolist()
    if isinstance(value, bool) or value is None:
        return repr(value)
    if isinstance(value, numbers.Integral):
        return str(int(value))
    if isinstance(value, numbers.Real):
        return repr(float(value))
    if isinstance(value, list):
        return "[" + ", ".join(show_value(v) for v in value) + "]"
    if isinstance(value, tuple):
        return "(" + ", ".join(show_value(v) for v in value) + ("," if len(value) == 1 else "") + ")"
    if isinstance(value, Mapping):
        return "{" + ", ".join(f"{show_value(k)}: {show_value(v)}" for k, v in value.items()) + "}"
    return repr(value)


class ParameterError(ValueError):
    """A parameter value or key broke a rule.  ``key`` is the dotted path, e.g. ``battery.Cth``."""

    def __init__(self, key: str, value: Any, rule: str):
        self.key, self.value, self.rule = key, value, rule
        super().__init__(f"{key} = {show_value(value)}: {rule}")


class ParameterWarning(UserWarning):
    """A valid parameter set that makes the model unphysical in a named way (e.g. ``Kt != Kv``)."""


POSITIVE = "must be > 0"
NON_NEGATIVE = "must be >= 0"
ANY_FINITE = "must be finite"
UNIT_INTERVAL = "must lie in [0, 1]"


def yaml_number_hint(value: Any) -> str:
    """A hint for numbers that YAML read as strings: PyYAML (YAML 1.1) reads ``1e4`` and ``1.0e7``
    as text; ``1.0e+4`` or ``10000.0`` are numbers."""
    if isinstance(value, str):
        try:
            float(value)
        except ValueError:
            return ""
        return f" (YAML reads {value!r} as text: write it with a decimal point and a signed exponent, e.g. 1.0e+4, or plainly)"
    return ""


def number(key: str, value: Any, rule: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ParameterError(key, value, f"must be a real number, got {type(value).__name__}" + yaml_number_hint(value))
    x = float(value)
    if not math.isfinite(x):
        raise ParameterError(key, value, "must be finite (not NaN or inf)")
    if rule == POSITIVE and not x > 0:
        raise ParameterError(key, value, POSITIVE)
    if rule == NON_NEGATIVE and not x >= 0:
        raise ParameterError(key, value, NON_NEGATIVE)
    if rule == UNIT_INTERVAL and not 0.0 <= x <= 1.0:
        raise ParameterError(key, value, UNIT_INTERVAL)
    return x


def check_value(key: str, value: Any, rule: str) -> float:
    """``value`` as a float if it obeys ``rule`` (the parameters' rules), else :class:`ParameterError`."""
    return number(key, value, rule)


def section_rules(cls) -> dict[str, str]:
    return {f.name: f.metadata["rule"] for f in fields(cls)}


def _suggest(key: str, allowed: list[str]) -> list[str]:
    """Close matches, case-insensitive first (``soc`` -> ``SOC``), then by spelling."""
    same_case = [a for a in allowed if a.lower() == key.lower()]
    return same_case or difflib.get_close_matches(key, allowed, n=1)


def check_keys(section: str, mapping: Any, allowed: Mapping[str, str]) -> None:
    if not isinstance(mapping, Mapping):
        raise ParameterError(section, mapping, f"must be a mapping with keys {sorted(allowed)}")
    for key in mapping:
        if key not in allowed:
            close = _suggest(str(key), list(allowed))
            hint = f"; did you mean '{close[0]}'?" if close else f"; allowed keys: {sorted(allowed)}"
            raise ParameterError(f"{section}.{key}", mapping[key], f"unknown key{hint}")
    for key in allowed:
        if key not in mapping:
            raise ParameterError(f"{section}.{key}", None, "missing required key")


def parameter_field(rule: str, doc: str):
    return dataclasses.field(metadata={"rule": rule, "doc": doc})


class _Section:
    """Shared constructor for the three parameter groups."""

    SECTION = ""

    @classmethod
    def from_mapping(cls, mapping: Any):
        rules = section_rules(cls)
        check_keys(cls.SECTION, mapping, rules)
        return cls(**{k: number(f"{cls.SECTION}.{k}", mapping[k], r) for k, r in rules.items()})

    def to_mapping(self) -> dict[str, float]:
        return dataclasses.asdict(self)


@dataclass(frozen=True)
class Battery(_Section):
    """Thevenin battery: ``Voc`` behind ``Rs`` and one ``Rth || Cth`` pair, SOC over ``Qnom``."""

    SECTION = "battery"
    Voc: float = parameter_field(POSITIVE, "open-circuit voltage [V]")
    Rs: float = parameter_field(NON_NEGATIVE, "series resistance [Ohm]")
    Rth: float = parameter_field(POSITIVE, "Thevenin resistance [Ohm]")
    Cth: float = parameter_field(POSITIVE, "Thevenin capacitance [F]")
    Qnom_Ah: float = parameter_field(POSITIVE, "nominal capacity [Ah]")

    @property
    def Qnom(self) -> float:
        """Nominal capacity in coulombs [C]."""
        return 3600.0 * self.Qnom_Ah


@dataclass(frozen=True)
class Drivetrain(_Section):
    """DC-equivalent PMSM drivetrain referred to the motor shaft."""

    SECTION = "drivetrain"
    Ra: float = parameter_field(NON_NEGATIVE, "armature resistance [Ohm]")
    La: float = parameter_field(POSITIVE, "armature inductance [H]")
    Kt: float = parameter_field(POSITIVE, "torque constant [N m/A]")
    Kv: float = parameter_field(POSITIVE, "back-EMF constant [V s/rad]")
    Jeq: float = parameter_field(POSITIVE, "equivalent inertia [kg m^2]")
    Beq: float = parameter_field(NON_NEGATIVE, "equivalent viscous friction [N m s/rad]")


@dataclass(frozen=True)
class InitialState(_Section):
    """Initial state in the paper's convention (``Vc`` is the capacitor-node voltage, ~Voc at rest)."""

    SECTION = "initial_state"
    Vc: float = parameter_field(ANY_FINITE, "Thevenin capacitor voltage [V]")
    ia: float = parameter_field(ANY_FINITE, "armature current [A]")
    wm: float = parameter_field(ANY_FINITE, "motor speed [rad/s]")
    SOC: float = parameter_field(UNIT_INTERVAL, "state of charge [-]")


_SECTIONS = {"battery": Battery, "drivetrain": Drivetrain, "initial_state": InitialState}


@dataclass(frozen=True)
class Plausible:
    """The range of a parameter over physical traction batteries and drivetrains, from one cell and a
    small motor to a heavy vehicle's pack and drive, in SI units; outside it by orders of magnitude
    a value is valid but almost surely a unit slip, named in ``below`` / ``above``.  Zero (allowed
    for ``Rs``, ``Ra``, ``Beq``: a lossless element) is not checked."""

    low: float | None
    high: float
    below: str
    above: str


#: One table of physical ranges, by symbol (:meth:`Parameters.plausibility_warnings`).  Wide on
#: purpose: every shipped config (``config/*.yaml``, the vehicles of ``config/vehicles/``) and the
#: tests' extreme-but-valid set (``La`` = 1 uH, ``Cth`` = 1e7 F, ``Qnom_Ah`` = 1e5 Ah) lie inside;
#: a value outside is 10^2 to 10^3 away from the paper's and from any real pack or machine.
#: In the slip texts ``{x}`` is the value, ``{per}`` it over 1000, ``{times}`` times 1000, ``{micro}`` times 1e6.
PLAUSIBLE: dict[str, Plausible] = {
    "Voc": Plausible(1.0, 2000.0, "kV typed as V? ({x} kV would be {times} V)", "mV typed as V? ({x} mV would be {per} V)"),
    "Rs": Plausible(1e-6, 10.0, "a unit slip?", "mOhm typed as Ohm? ({x} mOhm would be {per} Ohm)"),
    "Rth": Plausible(1e-6, 10.0, "a unit slip?", "mOhm typed as Ohm? ({x} mOhm would be {per} Ohm)"),
    "Cth": Plausible(1.0, 1e8, "mF and F confused? ({x} F is {times} mF; a battery's Cth is thousands of F)",
                     "a unit slip?"),
    "Qnom_Ah": Plausible(0.01, 1e6, "kAh typed as Ah?", "mAh or coulombs (A s) typed as Ah? ({x} mAh would be {per} Ah)"),
    "Ra": Plausible(1e-6, 10.0, "a unit slip?", "mOhm typed as Ohm? ({x} mOhm would be {per} Ohm)"),
    "La": Plausible(1e-7, 0.1, "uH and H confused? ({x} H is {micro} uH)", "mH typed as H? ({x} mH would be {per} H)"),
    "Kt": Plausible(1e-3, 100.0, "a unit slip?", "mN m/A typed as N m/A?"),
    "Kv": Plausible(1e-3, 100.0, "a unit slip?", "V/krpm typed as V s/rad? (1 V s/rad = 104.7 V/krpm)"),
    "Jeq": Plausible(1e-6, 1e4, "g m^2 and kg m^2 confused?", "kg cm^2 or g m^2 typed as kg m^2?"),
    "Beq": Plausible(None, 100.0, "", "a unit slip? (N m per rpm or per krpm typed as N m s/rad?)"),
}

#: The paper's Section 5.3 parameter set (Fig. 2), the defaults of :meth:`Parameters.paper` and of
#: sweeps (:func:`model.analysis.sweeps.sweep_poles`).  ``config/paper.yaml`` holds the same values for the
#: pipeline (a test checks that the two agree).
PAPER = {
    "battery": {"Voc": 400.0, "Rs": 0.04, "Rth": 0.02, "Cth": 10000.0, "Qnom_Ah": 100.0},
    "drivetrain": {"Ra": 0.05, "La": 0.001, "Kt": 1.0, "Kv": 1.0, "Jeq": 1.5, "Beq": 0.01},
    "initial_state": {"Vc": 400.0, "ia": 0.0, "wm": 0.0, "SOC": 1.0},
}


@dataclass(frozen=True)
class Parameters:
    """The full parameter set: ``battery``, ``drivetrain`` and ``initial_state``."""

    battery: Battery
    drivetrain: Drivetrain
    initial_state: InitialState

    @classmethod
    def from_mapping(cls, mapping: Any) -> "Parameters":
        """Build from a mapping with exactly the keys ``battery``, ``drivetrain``, ``initial_state``.

        Other top-level keys of a pipeline config (study settings) are not parameters: pass
        ``{k: config[k] for k in Parameters.SECTIONS}`` or use :meth:`from_config`.
        """
        if not isinstance(mapping, Mapping):
            raise ParameterError("parameters", mapping, "must be a mapping with keys " + str(list(_SECTIONS)))
        for key in mapping:
            if key not in _SECTIONS:
                close = difflib.get_close_matches(str(key), list(_SECTIONS), n=1)
                hint = f"; did you mean '{close[0]}'?" if close else f"; allowed keys: {list(_SECTIONS)}"
                raise ParameterError(str(key), mapping[key], f"unknown section{hint}")
        missing = [k for k in _SECTIONS if k not in mapping]
        if missing:
            raise ParameterError(missing[0], None, "missing required section")
        return cls(**{k: c.from_mapping(mapping[k]) for k, c in _SECTIONS.items()})

    @classmethod
    def from_config(cls, config: Mapping[str, Any]) -> "Parameters":
        """Build from a pipeline config, which also holds study settings beside the three sections."""
        picked = {k: config[k] for k in _SECTIONS if k in config}
        for missing in (k for k in _SECTIONS if k not in config):
            close = difflib.get_close_matches(missing, [str(k) for k in config], n=1, cutoff=0.7)
            if close:
                raise ParameterError(close[0], config[close[0]], f"unknown section; did you mean '{missing}'?")
        return cls.from_mapping(picked)

    SECTIONS = tuple(_SECTIONS)

    @classmethod
    def paper(cls) -> "Parameters":
        """The paper's Section 5.3 parameter set (:data:`PAPER`)."""
        return cls.from_mapping(PAPER)

    @staticmethod
    def rules() -> dict[str, tuple[str, str]]:
        """``{symbol: (section, rule)}`` for every parameter and initial-state value."""
        return {k: (sec, r) for sec, c in _SECTIONS.items() for k, r in section_rules(c).items()}

    def to_mapping(self) -> dict[str, dict[str, float]]:
        return {k: getattr(self, k).to_mapping() for k in _SECTIONS}

    def physical_warnings(self) -> list[str]:
        """Valid but unphysical choices, one sentence each (empty for the paper's set).

        ``Kt != Kv``: in SI units a lossless machine has ``Kt [N m/A] = Kv [V s/rad]``; otherwise the
        model creates (``Kv < Kt``) or destroys (``Kv > Kt``) energy at the rate ``(Kv - Kt) ia wm``,
        booked as ``coupling`` in the energy balance.
        """
        d = self.drivetrain
        out = []
        if d.Kt != d.Kv:
            out.append(f"drivetrain.Kt = {show_value(d.Kt)} differs from drivetrain.Kv = {show_value(d.Kv)}: the model "
                       f"{'creates' if d.Kv < d.Kt else 'destroys'} energy at the rate (Kv - Kt) ia wm "
                       "(a lossless machine has Kt = Kv in SI units); the energy balance books it as coupling_J")
        return out + self.plausibility_warnings()

    def plausibility_warnings(self) -> list[str]:
        """One sentence per parameter outside its :data:`PLAUSIBLE` range: valid, but orders of
        magnitude from any physical battery or drivetrain, with the likely unit slip named (e.g.
        ``battery.Cth = 0.005`` F: mF and F confused).  Empty for the paper's set and the shipped
        configs."""
        out = []
        for section in ("battery", "drivetrain"):
            for name, x in getattr(self, section).to_mapping().items():
                r = PLAUSIBLE[name]
                if x == 0.0:
                    continue
                low = r.low is not None and x < r.low
                if not (low or x > r.high):
                    continue
                unit = UNITS[name]
                span = f"{r.low:g} to {r.high:g} {unit}" if r.low is not None else f"at most {r.high:g} {unit}"
                slip = (r.below if low else r.above).format(x=show_value(x), per=f"{x / 1e3:g}", times=f"{x * 1e3:g}",
                                                            micro=f"{x * 1e6:g}")
                out.append(f"{section}.{name} = {show_value(x)} {unit} is orders of magnitude "
                           f"{'below' if low else 'above'} any physical {section}'s ({span}): {slip}")
        return out

    def replace(self, **changes: float) -> "Parameters":
        """A copy with some values changed, by symbol: ``p.replace(Cth=5000.0, Rs=0.0)``.

        The new values go through the same validation as a parameter file.
        """
        m = self.to_mapping()
        for name, value in changes.items():
            owners = [s for s, c in _SECTIONS.items() if name in section_rules(c)]
            if not owners:
                every = [n for c in _SECTIONS.values() for n in section_rules(c)]
                close = difflib.get_close_matches(name, every, n=1)
                hint = f"; did you mean '{close[0]}'?" if close else ""
                raise ParameterError(name, value, f"unknown parameter{hint}")
            m[owners[0]][name] = value
        return Parameters.from_mapping(m)

