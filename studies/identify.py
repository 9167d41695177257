"""``python -m studies.identify MEASUREMENTS.csv``: estimate the unified model's parameters from measurements.

Input: a CSV file (lines starting with ``#`` are comments, e.g. provenance), one row per sample, columns

========== ======= ===========================================================================
column     unit    meaning
========== ======= ===========================================================================
t_s        s       sample time, strictly increasing (any spacing)
Voc_V      V       battery open-circuit voltage (an input of the model), > 0
T_load_Nm  N m     load torque at the motor shaft (an input)
Vterm_V    V       measured terminal voltage          }
ia_A       A       measured armature current          } at least one of these four
wm_rad_s   rad/s   measured motor speed               }
SOC        1       measured state of charge, in [0, 1] (a fraction, not percent)
========== ======= ===========================================================================

Other columns are ignored (and named on stderr).  Every cell of the columns used must be a finite number.

Output (``--out ESTIMATES.csv``, else printed): ``parameter, estimate, ci_low, ci_high, identifiable``, then
``std, rel_halfwidth, linearity, unit, kind, reason``: one row per estimated parameter (physical units, the interval at
``--level``, default 95 %), then the nuisance parameters (``kind = nuisance``: ``SOC0`` when SOC is measured,
``Vc0``, ``ia0``, ``wm0`` with ``--initial free``).  A parameter the data cannot determine has ``identifiable = False`` and
blank interval and std (the rule: :mod:`model.identification.identify`; ``reason`` says which part failed).

Method (details and judgement calls: :mod:`model.identification.identify`, docs/identification.md): least squares
(``scipy.optimize.least_squares``) of the simulated against the measured signals; the simulation is
``model.unified(p, formulation)`` with ``model.core.simulate`` (exact zero-order hold: each logged input is held
from its sample to the next); initial state the equilibrium at the first inputs (``--initial equilibrium``,
the drive settled before the record) or estimated (``--initial free``: ``Vc0``, ``ia0``, ``wm0``, for a
window cut out of a longer drive, whose states carry the history before it); each signal is weighted by its noise level (``--sigma``, else estimated
from the data); the parameters not estimated, and the start of the search, come from the config
(``--config``, merged over ``config/paper.yaml`` and validated as a pipeline config is); ``--starts`` (default
2) runs the search from further starts (:func:`model.identification.powertrain_fit.start_values`) and flags a parameter that an
equally good start moves outside its interval (:func:`model.identification.powertrain_fit.compare_starts`).

Bad input (a missing or duplicated column, a non-number, NaN or empty cell, a time that does not increase, an unknown
``--params`` name, too few rows, a bad config) prints one ``error:`` line naming the column and the row
(data row, 1-based, and the file's line) and exits with status 2; nothing is written.
"""

from __future__ import annotations

import argparse
import csv
import difflib
import io
import sys
from pathlib import Path

import numpy as np
import pandas as pd

from model.identification import powertrain_fit as ident

__all__ = ["MeasurementError", "OptionError", "REQUIRED", "MEASURED", "MIN_ROWS", "read_measurements", "parse_params",
           "parse_sigma", "estimate", "estimates_table", "main"]

#: Input columns every file needs, and the measured signals' columns (at least one), by signal name.
REQUIRED = ("t_s", "Voc_V", "T_load_Nm")
MEASURED = dict(ident.SIGNALS)                     # signal -> column
COLUMN_SIGNAL = {c: s for s, c in MEASURED.items()}
#: Fewest data rows accepted (and there must be more residuals than unknowns).
MIN_ROWS = 10
#: Starts of the search by default (``--starts``): a second start catches an undetermined direction that the
#: local rule misses (a parameter the two end at outside each other's interval is flagged).
DEFAULT_STARTS = 2
UNITS = {"Rs": "Ohm", "Rth": "Ohm", "Cth": "F", "Ra": "Ohm", "La": "H", "Kt": "N m/A", "Kv": "V s/rad",
         "Jeq": "kg m^2", "Beq": "N m s/rad", "Qnom_Ah": "Ah", "SOC0": "1", "Vc0": "V", "ia0": "A", "wm0": "rad/s"}


class MeasurementError(ValueError):
    """A measurement file that cannot be used: names the column and the row where it can."""

    def __init__(self, message: str, column: str | None = None, row: int | None = None, line: int | None = None):
        self.column, self.row, self.line = column, row, line
        where = []
        if column is not None:
            where.append(f"column {column}")
        if row is not None:
            where.append(f"row {row}" + (f" (line {line})" if line is not None else ""))
        super().__init__((", ".join(where) + ": " if where else "") + message)


class OptionError(MeasurementError):
    """A bad command-line option (``--params``, ``--sigma``): its message names the option."""


def read_measurements(path) -> tuple[pd.DataFrame, list[str]]:
    """The file's columns ``t_s, Voc_V, T_load_Nm`` and the measured ones it has, as floats, validated.

    Returns ``(frame, ignored_columns)``; raises :class:`MeasurementError` (see the module docstring).
    Rows are numbered from 1 for the first data row; ``line`` is the line of the file.  A file whose
    header splits into the required columns at ``;``, a tab or ``|`` but not at commas is named as
    such (a spreadsheet export with another separator), rather than "missing required column".
    """
    from model import show_value

    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise MeasurementError("no such file") from None
    except (OSError, UnicodeDecodeError) as e:
        raise MeasurementError(f"cannot be read ({e})") from None
    kept, lines = [], []                      # data lines and their 1-based line numbers in the file
    for i, line in enumerate(text.splitlines(), start=1):
        if line.strip() == "" or line.lstrip().startswith("#"):
            continue
        kept.append(line)
        lines.append(i)
    if not kept:
        raise MeasurementError(f"no header line (columns {', '.join(REQUIRED)}, ...)")
    try:
        raw = pd.read_csv(io.StringIO("\n".join(kept)), dtype=str, keep_default_na=False, skipinitialspace=True)
    except (pd.errors.ParserError, ValueError) as e:
        raise MeasurementError(f"not a CSV table ({' '.join(str(e).split())})") from None
    raw.columns = [str(c).strip() for c in raw.columns]
    header = [c.strip() for c in next(csv.reader([kept[0]]))]
    for col in [*REQUIRED, *MEASURED.values()]:
        if header.count(col) > 1:         # pandas would rename the second one "col.1" and use the first silently
            raise MeasurementError(f"appears {header.count(col)} times in the header line (line {lines[0]}): "
                                   "which one is meant is ambiguous", column=col)
    for col in REQUIRED:
        if col not in raw.columns:
            for sep, name in ((";", "';'"), ("\t", "tab"), ("|", "'|'")):
                fields = [c.strip() for c in kept[0].split(sep)]
                if sep in kept[0] and all(c in fields for c in REQUIRED):
                    raise MeasurementError(f"the header line (line {lines[0]}) looks like a {name} separated file "
                                           f"({kept[0].strip()[:60]!r}): separate the columns with commas")
            close = difflib.get_close_matches(col, list(raw.columns), n=1)
            hint = f"; did you mean '{close[0]}'?" if close else ""
            raise MeasurementError(f"missing required column (have {list(raw.columns)}){hint}", column=col)
    measured = [c for c in MEASURED.values() if c in raw.columns]
    if not measured:
        raise MeasurementError(f"no measured signal: need at least one of the columns {list(MEASURED.values())} "
                               f"(have {list(raw.columns)})")
    ignored = [c for c in raw.columns if c not in REQUIRED and c not in measured]
    used = list(REQUIRED) + measured
    out = {}
    for col in used:
        cells = raw[col].astype(str).str.strip()
        values = pd.to_numeric(cells, errors="coerce").to_numpy(float)
        for k in np.flatnonzero(~np.isfinite(values)):
            cell = cells.iloc[k]
            what = ("empty cell" if cell == "" else f"{cell!r} is not a finite number"
                    if cell.lower() not in ("nan", "na", "n/a", "null") else f"{cell!r}: missing value (NaN)")
            raise MeasurementError(what, column=col, row=int(k) + 1, line=lines[k + 1])
        out[col] = values
    df = pd.DataFrame(out)
    if len(df) < MIN_ROWS:
        raise MeasurementError(f"{len(df)} data rows: at least {MIN_ROWS} needed")
    dt = np.diff(df["t_s"].to_numpy())
    bad = np.flatnonzero(~(dt > 0))
    if bad.size:
        k = int(bad[0]) + 1                   # 0-based index of the offending row
        raise MeasurementError(f"time must increase strictly: {show_value(df['t_s'].iloc[k])} after {show_value(df['t_s'].iloc[k - 1])}",
                               column="t_s", row=k + 1, line=lines[k + 1])
    for col, ok, rule in (("Voc_V", lambda v: v > 0, "must be > 0"),
                          ("SOC", lambda v: (v >= 0) & (v <= 1), "must lie in [0, 1] (a fraction, not percent)")):
        if col in df:
            bad = np.flatnonzero(~ok(df[col].to_numpy()))
            if bad.size:
                k = int(bad[0])
                raise MeasurementError(f"{show_value(df[col].iloc[k])} {rule}", column=col, row=k + 1, line=lines[k + 1])
    return df, ignored


def parse_params(text: str | None, signals) -> tuple[str, ...]:
    """``--params Rs,Rth,...`` (None: :func:`model.identification.powertrain_fit.default_parameters` for the measured signals)."""
    if text is None:
        return ident.default_parameters(signals)
    names = [n.strip() for n in text.split(",") if n.strip()]
    if not names:
        raise OptionError(f"--params {text!r}: no parameter names (estimable: {','.join(ident.PARAMETERS)})")
    for n in names:
        if n not in ident.PARAMETERS:
            close = difflib.get_close_matches(n, ident.PARAMETERS, n=1)
            hint = f"did you mean '{close[0]}'? " if close else ""
            raise OptionError(f"--params: unknown parameter {n!r}; {hint}estimable: {','.join(ident.PARAMETERS)}"
                                   + (" (Voc is an input: the Voc_V column)" if n == "Voc" else ""))
    if len(set(names)) != len(names):
        raise OptionError(f"--params {text!r}: a parameter is named twice")
    return tuple(names)


def parse_sigma(text: str | None, columns) -> dict | None:
    """``--sigma Vterm_V=0.1,ia_A=0.5``: the noise standard deviation of each measured column (all of them)."""
    if text is None:
        return None
    out = {}
    for item in (i.strip() for i in text.split(",") if i.strip()):
        col, _, value = item.partition("=")
        col = col.strip()
        if col not in COLUMN_SIGNAL:
            raise OptionError(f"--sigma: {col!r} is not a measured column ({', '.join(MEASURED.values())})")
        try:
            v = float(value)
        except ValueError:
            v = float("nan")
        if not (np.isfinite(v) and v > 0):
            raise OptionError(f"--sigma {col}={value!r}: must be a positive number")
        out[COLUMN_SIGNAL[col]] = v
    missing = [c for c in columns if COLUMN_SIGNAL[c] not in out]
    if missing:
        raise OptionError(f"--sigma: give every measured column, missing {missing}")
    return out


def estimate(df: pd.DataFrame, p0, params=None, *, formulation: str = "paper", initial: str = "equilibrium",
             sigma: dict | None = None, level: float = 0.95, starts: int = DEFAULT_STARTS) -> ident.PowertrainFit:
    """:func:`model.identification.powertrain_fit.fit_powertrain` on a frame of :func:`read_measurements`."""
    measured = {s: df[c].to_numpy() for s, c in MEASURED.items() if c in df}
    params = ident.default_parameters(measured) if params is None else tuple(params)
    n_unknown = len(params) + ("SOC" in measured) + 3 * (initial == "free")
    if len(df) * len(measured) <= n_unknown:
        raise MeasurementError(f"{len(df)} rows x {len(measured)} signals = {len(df) * len(measured)} residuals for "
                               f"{n_unknown} unknowns: need more rows")
    return ident.fit_powertrain(p0, df["t_s"].to_numpy(), df["Voc_V"].to_numpy(), df["T_load_Nm"].to_numpy(),
                                measured, params, formulation=formulation, initial=initial, sigma=sigma, level=level,
                                starts=starts)


def estimates_table(pf: ident.PowertrainFit) -> pd.DataFrame:
    """The output table: ``parameter, estimate, ci_low, ci_high, identifiable`` first (module docstring)."""
    t = pf.fit.table()
    t["rel_halfwidth"] = t["rel_halfwidth"].replace([np.inf, -np.inf], np.nan)
    t["unit"] = [UNITS.get(n, "") for n in t["parameter"]]
    t["kind"] = ["nuisance" if n in ident.NUISANCE else "physical" for n in t["parameter"]]
    return t[["parameter", "estimate", "ci_low", "ci_high", "identifiable", "std", "rel_halfwidth", "linearity", "unit",
              "kind", "reason"]]


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog="python -m studies.identify",
        description="Estimate the unified model's parameters (Rs, Rth, Cth, Ra, La, Kt, Kv, Jeq, Beq, Qnom_Ah) from "
                    "measurements by least squares on the simulation, with 95 % intervals from the Jacobian; a "
                    "parameter the data cannot determine is reported as not identifiable (blank interval). "
                    "Input columns: t_s, Voc_V, T_load_Nm and any of Vterm_V, ia_A, wm_rad_s, SOC ('#' lines are "
                    "comments). Output columns: parameter, estimate, ci_low, ci_high, identifiable, std, "
                    "rel_halfwidth, linearity, unit, kind, reason. Method: docs/identification.md.",
        epilog="example: python -m studies.identify results/tables/identification_measurements.csv "
               "--out estimates.csv --config my_start.yaml. Exit status 2 on a bad file or option (nothing written).")
    ap.add_argument("measurements", metavar="MEASUREMENTS.csv", help="the measurement file (columns above)")
    ap.add_argument("--out", metavar="ESTIMATES.csv", help="write the estimates here (default: print them)")
    ap.add_argument("--params", metavar="Rs,Rth,...",
                    help="parameters to estimate, comma-separated (default: all ten but Voc; Qnom_Ah only when "
                         "SOC is measured); the others are taken from the config")
    ap.add_argument("--config", metavar="FILE", action="append", default=[],
                    help="config file(s) merged over config/paper.yaml (validated as for the pipeline): the values "
                         "of the parameters not estimated and the start of the search (repeatable)")
    ap.add_argument("--formulation", choices=("paper", "thevenin"), default="paper",
                    help="the unified model's formulation (docs/model.md); the same for constant Voc")
    ap.add_argument("--initial", choices=ident.INITIAL, default="equilibrium",
                    help="initial state: 'equilibrium' at the first inputs (default), or 'free': Vc0, ia0, wm0 "
                         "estimated (a window cut out of a longer drive)")
    ap.add_argument("--sigma", metavar="COL=STD,...",
                    help="noise standard deviation of every measured column, e.g. Vterm_V=0.1,ia_A=0.5,wm_rad_s=0.1 "
                         "(default: estimated from the data)")
    ap.add_argument("--level", type=float, default=0.95, help="confidence level of the intervals (default 0.95)")
    ap.add_argument("--starts", type=int, default=DEFAULT_STARTS, metavar="N",
                    help=f"starts of the search (default {DEFAULT_STARTS}): the config's values, then every estimated "
                         "parameter divided by 1.5, then patterns of x1.5 and /1.5; a parameter that an equally good "
                         "start puts outside its interval is flagged. 1: the config's start only")
    return ap


def _fail(message: str) -> int:
    print(f"error: {message}", file=sys.stderr)
    return 2


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    import model
    from studies import settings

    if not 0 < args.level < 1:
        return _fail(f"--level {args.level}: must be in (0, 1)")
    if args.starts < 1:
        return _fail(f"--starts {args.starts}: must be an integer >= 1")
    try:
        config = settings.merged_config(args.config)
        p0 = settings.check_config(config)
    except (settings.ConfigError, model.ParameterError) as err:
        return _fail(f"invalid configuration: {err}")
    try:
        df, ignored = read_measurements(args.measurements)
        columns = [c for c in MEASURED.values() if c in df]
        params = parse_params(args.params, [COLUMN_SIGNAL[c] for c in columns])
        sigma = parse_sigma(args.sigma, columns)
        if ignored:
            print(f"note: ignoring the column(s) {ignored}", file=sys.stderr)
        pf = estimate(df, p0, params, formulation=args.formulation, initial=args.initial, sigma=sigma,
                      level=args.level, starts=args.starts)
    except OptionError as err:
        return _fail(str(err))
    except MeasurementError as err:
        return _fail(f"{args.measurements}: {err}")
    table = estimates_table(pf)
    summary = [f"# {len(df)} rows, signals {', '.join(columns)}; formulation {args.formulation}, initial {args.initial}; "
               f"noise {pf.sigma_source}: " + ", ".join(f"{MEASURED[s]} {v:.4g}" for s, v in pf.sigma.items()),
               f"# fit: {pf.fit.message} ({pf.fit.nfev} evaluations); weighted residual RMS {pf.fit.residual_rms:.4g}; "
               f"identifiable: {int(pf.fit.identifiable.sum())} of {len(pf.fit.names)}",
               f"# starts: {len(pf.start_costs)}, sums of squares " + ", ".join(f"{c:.8g}" for c in pf.start_costs)
               + f"; reported: start {pf.best_start}"]
    if args.out:
        from studies.output.files import write_csv

        write_csv(table, args.out)
        print("\n".join(summary))
        print(args.out)
    else:
        print("\n".join(summary), file=sys.stderr)
        sys.stdout.write(table.to_csv(index=False, lineterminator="\n"))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
