"""Parameter identification from synthetic measurements (beyond the paper, issue 13).

Known parameters (the config's: the paper's set) drive the unified model through a designed load-torque
excitation; the signals get sensor noise; :func:`model.identification.powertrain_fit.fit_powertrain` (the method of
``python -m studies.identify``) estimates the parameters back from a start ``start_factor`` away from the
truth (alternately times and divided by it); the table compares the estimates and their intervals with the
truth.

Excitation (config ``studies.identification``), on ``T_load`` only: ``Voc`` is the battery's open-circuit
voltage, not an input an experimenter can modulate (and in the paper's formulation it acts only through the
``Rth Cth`` low-pass), so it stays at the configured ``Voc``.  ``T_load`` is a square wave between
``T_load_low_Nm`` and ``T_load_high_Nm`` of period ``square_period_s`` plus a PRBS of +-``prbs_amplitude_Nm``
with clock ``prbs_clock_s``:

* the square wave's long plateaus (30 s at the defaults) excite the electrochemical mode
  (``Rth Cth`` = 200 s): after each current step the terminal voltage drifts by ``Rth dI (1 - e^(-t/Rth Cth))``;
  its curvature over a plateau separates ``Rth`` from ``Cth`` (over a window much shorter than ``Rth Cth`` the
  drift is a ramp of slope ``dI/Cth`` and only ``Cth`` shows); the two current levels give ``Beq`` and ``Kt``
  through the steady current;
* the PRBS's power is within 3 dB of flat up to about ``0.44 / prbs_clock_s`` (2.2 Hz = 14 rad/s at 0.2 s),
  covering the electromechanical mode (8.2 rad/s at the paper's values: ``Jeq``, ``Kt``, ``Kv``), and each of
  its switchings is a step that also excites the electrical mode (82 rad/s: ``La``, ``Ra + Rs``); it
  decorrelates the fast parameters from the slow ones.

Noise: white Gaussian, standard deviation ``noise`` per signal (defaults: ``Vterm`` 0.1 V, ``ia`` 0.5 A,
``wm`` 0.1 rad/s, ``SOC`` 1e-4: a DC-link voltage sensor, a Hall current sensor, a resolver's speed estimate
and a BMS's coulomb count), then rounded to ``resolution`` (a tenth of the noise or finer: the quantisation adds
``q^2/12`` to the variance, under 0.1 %); one random stream (``seed``) for the PRBS and then the noise of each
signal in the order ``Vterm, ia, wm, SOC``.  The record starts at the equilibrium of the first inputs with
``SOC = SOC0``.

Cases (rows of ``tables/identification.csv``, grouped by ``case``):

``full``      ``Vterm, ia, wm, SOC`` over the whole record; every parameter (``Qnom_Ah`` too) and ``SOC0``;
``no_vterm``  ``ia, wm`` only, the drivetrain parameters and ``Rs`` unknown (``Rth``, ``Cth`` from the config):
              ``Rs`` and ``Ra`` enter only as ``Ra + Rs`` (the armature loop), so neither is identifiable on its
              own -- a structural case, flagged -- while the others are;
``short_wm``  ``wm`` only over ``short_window_s`` from ``short_window_start_s``, ``Rth`` and ``Cth`` unknown
              (the rest from the config), the initial states free (``initial="free"``: a window cut out of a
              drive): the RC pair moves ``Vc`` by about ``ia t / Cth`` (0.05 V in 10 s), below what ``wm``'s
              noise resolves -- a practical case, flagged.

Columns: ``case, signals, window_s, initial, parameter, kind, unit, true, start, estimate, ci_low, ci_high,
identifiable, covers, rel_error, std, rel_halfwidth, reason``.  ``true`` of a nuisance parameter is the
noise-free simulation's value; ``covers`` (the interval contains ``true``) is blank where the parameter is not
identifiable, as are ``ci_low``, ``ci_high``, ``std`` (and ``rel_halfwidth`` where the Jacobian is singular);
``rel_error = estimate / true - 1``.  ``tables/identification_measurements.csv`` is the ``full`` case's
measurement file in the CLI's input format (its provenance: this docstring and the config's
``studies.identification``; a pipeline table has no comment lines): ``python -m studies.identify`` on it with
``--config`` giving the same start reproduces the ``full`` rows.  ``figures/identification.png``:
measured against fitted signals of the ``full`` case, the whole record and a 2 s zoom.

Model functions: :func:`model.identification.powertrain_fit.predict`, :func:`model.identification.powertrain_fit.fit_powertrain`, :func:`model.core.simulate`.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

import model
from model.identification import powertrain_fit as ident
from studies import registry
from studies.output import new_figure, save_figure, write_csv
from studies.output.markdown import md_table

#: The measured signals in the order of their CSV columns and of the random stream.
SIGNAL_ORDER = ("Vterm", "ia", "wm", "SOC")
COLUMNS = {s: ident.SIGNALS[s] for s in SIGNAL_ORDER}
#: The cases: (name, signals, params (None: the default set), initial, short window?)
CASES = (("full", ("Vterm", "ia", "wm", "SOC"), None, "equilibrium", False),
         ("no_vterm", ("ia", "wm"), ("Rs", "Ra", "La", "Kt", "Kv", "Jeq", "Beq"), "equilibrium", False),
         ("short_wm", ("wm",), ("Rth", "Cth"), "free", True))
TABLE_COLUMNS = ["case", "signals", "window_s", "initial", "parameter", "kind", "unit", "true", "start", "estimate",
                 "ci_low", "ci_high", "identifiable", "covers", "rel_error", "std", "rel_halfwidth", "linearity", "reason"]


def _not_identifiable(df):
    return df["identifiable"].astype(str) != "True"


def _identifiable(df):
    return df["identifiable"].astype(str) == "True"


def report_section(t: dict, ctx: dict) -> list[str]:
    d = t["identification"]
    s = ctx["config"]["studies"]["identification"]
    n_ident = d[_identifiable(d)]
    covered = n_ident["covers"].astype(str) == "True"
    return ["## Parameter identification (beyond the paper)", "",
            f"Synthetic measurements ({s['horizon_s']:g} s at {s['dt_s']:g} s; load-torque square wave "
            f"{s['T_load_low_Nm']:g}/{s['T_load_high_Nm']:g} N m plus a +-{s['prbs_amplitude_Nm']:g} N m PRBS; "
            "sensor noise per signal) from the config's parameters, identified back by least squares on the "
            "simulation (`model.identification.identify`, the method of `python -m studies.identify`). "
            f"{int(covered.sum())} of {len(n_ident)} identifiable estimates have the truth inside their "
            f"{100 * s['level']:g} % interval; the parameters the data cannot determine are flagged, not given "
            "an interval.", "",
            md_table(d[["case", "parameter", "true", "estimate", "ci_low", "ci_high", "identifiable", "rel_error",
                        "reason"]]), "",
            "![identification](figures/identification.png)", ""]


STUDY = registry.Study(
    name="identification", order=130, category="Identification", reads=("identification",),
    outputs={
        "table": registry.table("tables/identification.csv", "identification_table",
                                columns=["case", "parameter", "true", "estimate", "ci_low", "ci_high", "identifiable",
                                         "covers", "rel_error"],
                                blanks={"ci_low": _not_identifiable, "ci_high": _not_identifiable,
                                        "std": _not_identifiable, "rel_halfwidth": _not_identifiable,
                                        "linearity": _not_identifiable, "reason": _identifiable}),
        "measurements": registry.table("tables/identification_measurements.csv", "identification_measurements",
                                       columns=["t_s", "Voc_V", "T_load_Nm", "Vterm_V", "ia_A", "wm_rad_s", "SOC"]),
        "fig": registry.figure("figures/identification.png", "identification"),
    },
    report=report_section,
)


def check_settings(s: dict) -> None:
    """Cross-field rules of ``studies.identification`` (called by :func:`studies.settings.check_config`)."""
    from studies.identify import MIN_ROWS
    from studies.settings import MAX_SAMPLES, ConfigError

    key = "studies.identification."
    if s["dt_s"] > s["horizon_s"] / MIN_ROWS:
        raise ConfigError(key + "dt_s", s["dt_s"], f"must give at least {MIN_ROWS} samples over horizon_s = {s['horizon_s']}")
    if s["horizon_s"] / s["dt_s"] > MAX_SAMPLES:
        raise ConfigError(key + "dt_s", s["dt_s"], f"gives {s['horizon_s'] / s['dt_s']:.3g} samples; at most {MAX_SAMPLES}")
    if s["prbs_clock_s"] < s["dt_s"]:
        raise ConfigError(key + "prbs_clock_s", s["prbs_clock_s"], f"must be >= dt_s = {s['dt_s']} (one sample at least)")
    end = s["short_window_start_s"] + s["short_window_s"]
    if end > s["horizon_s"]:
        raise ConfigError(key + "short_window_s", s["short_window_s"],
                          f"the short window ends at {end:g} s, after horizon_s = {s['horizon_s']}")
    if s["short_window_s"] < MIN_ROWS * s["dt_s"]:
        raise ConfigError(key + "short_window_s", s["short_window_s"], f"must hold at least {MIN_ROWS} samples of dt_s")


# ------------------------------------------------------------------------------------------ synthetic data
def excitation(s: dict, Voc: float, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``t``, ``Voc``, ``T_load`` of the designed experiment (module docstring)."""
    t = model.time_grid(s["horizon_s"], s["dt_s"])
    half = s["square_period_s"] / 2.0
    square = np.where((np.floor(t / half + 1e-9) % 2) == 0, s["T_load_low_Nm"], s["T_load_high_Nm"])
    clock = np.floor(t / s["prbs_clock_s"] + 1e-9).astype(int)
    bits = rng.integers(0, 2, int(clock.max()) + 1) * 2.0 - 1.0
    T = square + s["prbs_amplitude_Nm"] * bits[clock]
    return t, np.full(t.size, float(Voc)), T


def synthesize(p: model.Parameters, s: dict, seed: int | None = None):
    """The measurement frame (CLI columns, noisy and rounded) and the noise-free signals
    (``{signal: array}``: the states and the measured outputs, :func:`model.identification.powertrain_fit.predict` from
    the equilibrium at the first inputs)."""
    rng = np.random.default_rng(s["seed"] if seed is None else seed)
    t, Voc, T = excitation(s, p.battery.Voc, rng)
    sim = ident.predict(p, t, Voc, T, ("Vc", "ia", "wm", "SOC", "Vterm"), s["formulation"], s["SOC0"])
    cols = {"t_s": t, "Voc_V": Voc, "T_load_Nm": T}
    for sig in SIGNAL_ORDER:
        col = COLUMNS[sig]
        noisy = sim[sig] + s["noise"][col] * rng.standard_normal(t.size)
        q = s["resolution"][col]
        cols[col] = np.round(noisy / q) * q
    return pd.DataFrame(cols), sim


def start_parameters(p: model.Parameters, params, factor: float) -> model.Parameters:
    """The search's start: the true value times ``factor``, divided by it, times it, ... in the order of
    :data:`model.identification.identify.PARAMETERS` (the parameters not estimated keep their true values)."""
    flat = {**p.battery.to_mapping(), **p.drivetrain.to_mapping()}
    changes = {n: flat[n] * (factor if i % 2 == 0 else 1.0 / factor)
               for i, n in enumerate(ident.PARAMETERS) if n in params}
    return p.replace(**changes)


def fit_case(p: model.Parameters, s: dict, data: pd.DataFrame, sim, case) -> tuple[pd.DataFrame, ident.PowertrainFit]:
    """One case's rows of the table and its fit."""
    name, signals, params, initial, short = case
    if short:
        a = int(np.searchsorted(data["t_s"].to_numpy(), s["short_window_start_s"] - 1e-9))
        b = int(np.searchsorted(data["t_s"].to_numpy(), s["short_window_start_s"] + s["short_window_s"] + 1e-9))
    else:
        a, b = 0, len(data)
    d = data.iloc[a:b]
    measured = {sig: d[COLUMNS[sig]].to_numpy() for sig in signals}
    params = ident.default_parameters(signals) if params is None else params
    p_start = start_parameters(p, params, s["start_factor"])
    pf = ident.fit_powertrain(p_start, d["t_s"].to_numpy(), d["Voc_V"].to_numpy(), d["T_load_Nm"].to_numpy(),
                              measured, params, formulation=s["formulation"], initial=initial, level=s["level"])
    flat = {**p.battery.to_mapping(), **p.drivetrain.to_mapping(), "SOC0": float(sim["SOC"][a]),
            "Vc0": float(sim["Vc"][a]), "ia0": float(sim["ia"][a]), "wm0": float(sim["wm"][a])}
    start = {**p_start.battery.to_mapping(), **p_start.drivetrain.to_mapping()}
    from studies.identify import estimates_table

    est = estimates_table(pf)
    true = est["parameter"].map(flat).to_numpy(float)
    ident_ = est["identifiable"].to_numpy(bool)
    covers = (est["ci_low"].to_numpy() <= true) & (true <= est["ci_high"].to_numpy())
    rows = pd.DataFrame({
        "case": name, "signals": ",".join(COLUMNS[sg] for sg in signals),
        "window_s": float(d["t_s"].iloc[-1] - d["t_s"].iloc[0]), "initial": initial,
        "parameter": est["parameter"], "kind": est["kind"], "unit": est["unit"], "true": true,
        "start": [start.get(n, np.nan) for n in est["parameter"]],
        "estimate": est["estimate"], "ci_low": est["ci_low"], "ci_high": est["ci_high"],
        "identifiable": ident_,
        "covers": pd.array([bool(c) if i else pd.NA for c, i in zip(covers, ident_)], dtype="boolean"),
        "rel_error": est["estimate"].to_numpy() / true - 1.0,
        "std": est["std"], "rel_halfwidth": est["rel_halfwidth"], "linearity": est["linearity"],
        "reason": est["reason"]})
    # a nuisance parameter's start is the equilibrium under the start parameters, not a config value
    rows.loc[rows["kind"] == "nuisance", "start"] = [
        float(v) for v in np.asarray(_nuisance_start(pf, p_start, d, s), float)]
    return rows, pf


def _nuisance_start(pf, p_start, d, s):
    """The start of each nuisance parameter, as :func:`model.identification.powertrain_fit.fit_powertrain` chose it."""
    out = []
    xeq = ident.initial_state(p_start, [d["Voc_V"].iloc[0], d["T_load_Nm"].iloc[0]], s["formulation"])
    for n in pf.fit.names:
        if n == ident.SOC0:
            out.append(float(np.clip(d["SOC"].iloc[0], 1e-9, 1 - 1e-9)))
        elif n in ident.FREE_STATES:
            out.append(float(xeq[("Vc", "ia", "wm", "SOC").index(ident.FREE_STATES[n])]))
    return out


def compute(p: model.Parameters, s: dict):
    """``(table, measurements, fits, sim)`` of the configured run (:func:`run` with the config's seed and every
    case)."""
    return run(p, s)


def run(p: model.Parameters, s: dict, seed: int | None = None, cases=CASES):
    """``(table, measurements, fits, sim)``: the rows of every case, the measurement frame, the fits by case
    and the noise-free signals; ``seed`` replaces the config's (the coverage tests), ``cases`` a subset."""
    data, sim = synthesize(p, s, seed)
    parts, fits = [], {}
    for case in cases:
        rows, pf = fit_case(p, s, data, sim, case)
        parts.append(rows)
        fits[case[0]] = pf
    return pd.concat(parts, ignore_index=True)[TABLE_COLUMNS], data, fits, sim


def figure(data: pd.DataFrame, pf: ident.PowertrainFit, s: dict):
    """Measured (grey) against fitted (colour) signals of the ``full`` case: the record and a 2 s zoom."""
    fig, axes = new_figure(5, 2, size=(11, 10), layout=None, sharex="col",
                           gridspec_kw={"width_ratios": [2.2, 1.0]})
    fig.subplots_adjust(left=0.085, right=0.985, bottom=0.055, top=0.93, hspace=0.09, wspace=0.17)
    t = data["t_s"].to_numpy()
    z0 = s["square_period_s"] / 2.0 - 0.5
    zoom = (t >= z0) & (t <= z0 + 2.0)
    rows = [("T_load_Nm", None, "T_load [N m]"), ("Vterm_V", "Vterm", "Vterm [V]"), ("ia_A", "ia", "ia [A]"),
            ("wm_rad_s", "wm", "wm [rad/s]"), ("SOC", "SOC", "SOC [-]")]
    for k, (col, sig, label) in enumerate(rows):
        for j, sel in enumerate((slice(None), zoom)):
            ax = axes[k, j]
            if sig is None:
                ax.plot(t[sel], data[col].to_numpy()[sel], color="k", lw=0.8)
            else:
                ax.plot(t[sel], data[col].to_numpy()[sel], color="0.65", lw=0.5, label="measured")
                ax.plot(t[sel], pf.predicted[sig][sel], color="C0", lw=1.0, label="fitted")
            ax.grid(True, alpha=0.3)
            if j == 0:
                ax.set_ylabel(label)
    # the legend above the panels, outside every data curve (inside the Vterm panel it covered the data)
    handles, labels = axes[1, 0].get_legend_handles_labels()
    fig.legend(handles, labels, fontsize=9, loc="upper center", ncol=2, frameon=False, bbox_to_anchor=(0.5, 0.998))
    axes[0, 0].set_title(f"full case: measured vs fitted ({s['horizon_s']:g} s at {s['dt_s']:g} s)")
    axes[0, 1].set_title(f"zoom {z0:g}-{z0 + 2:g} s (square-wave step)", fontsize=10)
    axes[-1, 0].set_xlabel("t [s]")
    axes[-1, 1].set_xlabel("t [s]")
    return fig


def main(config: dict, outputs: dict, config_text: str | None = None) -> None:
    p = model.Parameters.from_config(config)
    s = dict(STUDY.settings(config))
    table, data, fits, _ = compute(p, s)
    write_csv(table, outputs["table"])
    write_csv(data, outputs["measurements"])
    save_figure(figure(data, fits["full"], s), outputs["fig"])


if __name__ == "__main__":  # python -m studies.identification --help
    from studies import cli

    raise SystemExit(cli.main(STUDY))
