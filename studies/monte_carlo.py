"""Study 10, Monte Carlo tolerances: how far the model's dynamics move when every parameter is off
by up to its tolerance (beyond the paper; the performance issue's robustness study).

Sampling.  Every parameter of :data:`model.analysis.sweeps.SWEEP_COLUMNS` is drawn uniformly within
``nominal * (1 +/- tolerance)`` (``studies.monte_carlo.tolerance``: one fraction for all, default
0.2, or a mapping ``{parameter: fraction}`` that lists the parameters that vary, the rest staying
nominal).  ``Kt`` and ``Kv`` are one physical constant in SI units (a PMSM's torque and back-EMF
constants): they are drawn together (``Kv = Kt * Kv0 / Kt0``), so no sample creates or destroys
energy; the tolerance key is ``Kt``.  Samples come in fixed blocks of :data:`BLOCK`; block ``b``
draws its uniforms from ``numpy.random.default_rng([seed, b])`` for every parameter (also those
that do not vary, so changing one tolerance changes no other draw), and a shard is a run of whole
blocks.  Each block is computed as its own batch, so the merged samples, and every table and
figure made from them, are bit-identical whatever the shard count (a test).

Per sample (:func:`model.analysis.ensemble.metrics`, closed form on the batch): the drivetrain pair and the
electrochemical pole, the pair's natural frequency and damping ratio, the ``Voc -> wm`` and
``T_load -> wm`` bandwidths, and the configured load step (``studies.step_load``: from
``T_load_before_Nm`` to ``T_load_step_Nm``, observed for ``horizon_s - t_step_s``) from
equilibrium: current before, peak current, current at the horizon end, terminal-voltage sag,
speed drop.

Outputs: ``tables/monte_carlo.csv`` (one row per quantity: the nominal value, mean, std and
quantiles; one row per event: its probability with a 95 % Wilson interval: a complex pair, a
peak current above ``current_limit_A``, a pair damping ratio below 0.5),
``tables/monte_carlo_samples.csv`` (every sample's parameters and results, the first
``samples_table_max`` samples when there are more), ``tables/monte_carlo_sensitivity.csv``
(Spearman's rank correlation of every result with every varied parameter, ranked by magnitude,
on the first ``sensitivity_max`` samples), ``figures/monte_carlo.png`` (histograms),
``figures/monte_carlo_sensitivity.png``.

In the pipeline the samples are computed by ``studies.monte_carlo.shards`` Snakemake jobs
(rule ``monte_carlo_shard``, wildcard ``{index}``, files under ``{results}/.pipeline/shards/``)
and merged by the rule ``monte_carlo``; ``python -m studies.monte_carlo`` computes every shard in
one process.
"""

from __future__ import annotations

import logging
import time

import numpy as np
import pandas as pd
import scipy.stats

import model
from model.analysis import ensemble
from model.analysis.sweeps import SWEEP_COLUMNS
from studies import registry
from studies.output import new_figure, save_figure, write_csv
from studies.output.shards import load_columns, save_columns
from studies.output.markdown import md_table
from studies.settings import ConfigError

log = logging.getLogger(__name__)

#: Samples per block: the unit of random streams, batches and shards.
BLOCK = 1024
#: The parameters drawn (Kv follows Kt), in the order of the uniforms of a block.
DRAWN = tuple(c for c in SWEEP_COLUMNS if c != "Kv")
UNITS = {"Voc": "V", "Rs": "Ohm", "Rth": "Ohm", "Cth": "F", "Qnom_Ah": "Ah", "Ra": "Ohm", "La": "H",
         "Kt": "N m/A", "Kv": "V s/rad", "Jeq": "kg m^2", "Beq": "N m s/rad"}
QUANTILES = (0.01, 0.05, 0.25, 0.5, 0.75, 0.95, 0.99)
DIST_COLUMNS = ["nominal", "mean", "std", "min", *[f"p{round(100 * q):02d}" for q in QUANTILES], "max", "nan_count"]
PROB_COLUMNS = ["probability", "ci_low", "ci_high", "count"]
TABLE_COLUMNS = ["kind", "quantity", "unit", "description", *DIST_COLUMNS, *PROB_COLUMNS, "samples"]
#: results that get a histogram and a sensitivity ranking
RESULTS = [k for k in ensemble.METRICS if k not in ("pair_complex",)]
#: The columns of the samples (and of a shard file: :func:`studies.output.shards.save_columns`).
SAMPLE_COLUMNS = ("sample", *SWEEP_COLUMNS, *ensemble.METRICS)
ZETA_LOW = 0.5


def _is_prob(df):
    return df["kind"] == "probability"


def _is_dist(df):
    return df["kind"] == "distribution"


def _no_bandwidth(df):
    """Any sample: a gain that never drops to 1/sqrt 2 of its DC value has no bandwidth (blank)."""
    return pd.Series(True, index=df.index)


def report_section(t: dict, ctx: dict) -> list[str]:
    mc = t["monte_carlo"]
    s = ctx["config"]["studies"]["monte_carlo"]
    dist = mc[mc["kind"] == "distribution"][["quantity", "unit", "nominal", "p05", "p50", "p95"]]
    prob = mc[mc["kind"] == "probability"][["quantity", "probability", "ci_low", "ci_high", "count", "samples"]]
    sens = t["monte_carlo_sensitivity"]
    top = sens[sens["rank"] == 1][["quantity", "parameter", "spearman_rho"]]
    return ["## Monte Carlo tolerances (beyond the paper)", "",
            f"{int(mc['samples'].iloc[0])} samples, every parameter uniform within its tolerance "
            f"(`studies.monte_carlo.tolerance` = {s['tolerance']!r}; Kt and Kv drawn together), seed {s['seed']}.", "",
            md_table(dist), "", md_table(prob), "",
            "The parameter whose tolerance moves each result most (Spearman's rank correlation; full ranking: "
            "`tables/monte_carlo_sensitivity.csv`):", "", md_table(top), "",
            "![Monte Carlo histograms](figures/monte_carlo.png)", "",
            "![Monte Carlo sensitivity](figures/monte_carlo_sensitivity.png)", ""]


STUDY = registry.Study(
    name="monte_carlo", order=100, category="Monte Carlo tolerances", reads=("monte_carlo", "step_load"),
    shards="shards",
    outputs={
        "table": registry.table("tables/monte_carlo.csv", "monte_carlo_table", columns=TABLE_COLUMNS,
                                blanks={**{c: _is_prob for c in DIST_COLUMNS if c != "nan_count"},
                                        "nan_count": _is_prob, **{c: _is_dist for c in PROB_COLUMNS}}),
        "samples": registry.table("tables/monte_carlo_samples.csv", "monte_carlo_samples",
                                  columns=["sample", *SWEEP_COLUMNS, *ensemble.METRICS],
                                  blanks={"bw_voc_wm_rad_s": _no_bandwidth, "bw_tload_wm_rad_s": _no_bandwidth},
                                  html=False),                # 7 MB: kept out of the HTML report
        "sensitivity": registry.table("tables/monte_carlo_sensitivity.csv", "monte_carlo_sensitivity_table",
                                      columns=["quantity", "parameter", "spearman_rho", "rank"]),
        "fig": registry.figure("figures/monte_carlo.png", "monte_carlo"),
        "fig_sensitivity": registry.figure("figures/monte_carlo_sensitivity.png", "monte_carlo_sensitivity"),
    },
    report=report_section,
)


# ------------------------------------------------------------------------------ sampling
def tolerances(settings: dict) -> dict[str, float]:
    """``{parameter: fraction}`` of every drawn parameter (0 for those that do not vary)."""
    tol = settings["tolerance"]
    if isinstance(tol, dict):
        return {k: float(tol.get(k, 0.0)) for k in DRAWN}
    return {k: float(tol) for k in DRAWN}


def blocks(samples: int) -> int:
    return -(-int(samples) // BLOCK)


def check_settings(s: dict) -> None:
    """The rule of ``studies.monte_carlo`` (``STUDY.check``): at most one shard per block of samples."""
    mc = s["monte_carlo"]
    if mc["shards"] > blocks(mc["samples"]):
        raise ConfigError("studies.monte_carlo.shards", mc["shards"],
                          f"more shards than blocks of {BLOCK} samples ({blocks(mc['samples'])} for samples = "
                          f"{mc['samples']}); use at most {blocks(mc['samples'])}")


def shard_blocks(index: int, count: int, samples: int) -> range:
    """The blocks of shard ``index`` of ``count``: contiguous, as equal as possible, in order."""
    nb = blocks(samples)
    return range(index * nb // count, (index + 1) * nb // count)


def draw_block(p: model.Parameters, settings: dict, block: int) -> pd.DataFrame:
    """The parameter table of one block (:data:`BLOCK` rows, fewer for the last), see the module docstring."""
    n = min(BLOCK, int(settings["samples"]) - block * BLOCK)
    rng = np.random.default_rng([int(settings["seed"]), int(block)])
    u = rng.uniform(-1.0, 1.0, size=(n, len(DRAWN)))
    tol = tolerances(settings)
    cols = {}
    for j, k in enumerate(DRAWN):
        section = "battery" if k in ("Voc", "Rs", "Rth", "Cth", "Qnom_Ah") else "drivetrain"
        nominal = float(getattr(getattr(p, section), k))
        cols[k] = nominal * (1.0 + tol[k] * u[:, j])
    cols["Kv"] = cols["Kt"] * (p.drivetrain.Kv / p.drivetrain.Kt)
    return pd.DataFrame({k: cols[k] for k in SWEEP_COLUMNS})


def _metrics(p: model.Parameters, table: pd.DataFrame, settings: dict) -> dict[str, np.ndarray]:
    step = settings["step_load"]
    mc = settings["monte_carlo"]
    m = ensemble.metrics(table, mc["formulation"], p, T_before=float(step["T_load_before_Nm"]),
                         T_after=float(step["T_load_step_Nm"]),
                         horizon=float(step["horizon_s"]) - float(step["t_step_s"]))
    m.pop("poles")
    return m


def compute_shard(p: model.Parameters, settings: dict, index: int, count: int) -> dict[str, np.ndarray]:
    """Every sample of shard ``index`` of ``count``: ``{column: array}`` with ``sample``, the
    parameters and the results; each block a batch of its own (module docstring)."""
    mc = settings["monte_carlo"]
    parts = []
    todo = shard_blocks(index, count, mc["samples"])
    t0, last = time.perf_counter(), -1.0
    for i, b in enumerate(todo):
        table = draw_block(p, mc, b)
        m = _metrics(p, table, settings)
        part = {"sample": np.arange(b * BLOCK, b * BLOCK + len(table), dtype=float)}
        part.update({k: table[k].to_numpy() for k in SWEEP_COLUMNS})
        part.update(m)
        parts.append(part)
        el = time.perf_counter() - t0
        if el - last >= 5.0 or i == len(todo) - 1:   # progress for long runs, every 5 s
            last = el
            log.info("shard %d/%d: %d of %d blocks (%d samples) in %.1f s", index + 1, count, i + 1, len(todo),
                     (i + 1) * BLOCK, el)
    return _join(parts)


def _join(parts: list[dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
    if not parts:
        return {k: np.empty(0) for k in SAMPLE_COLUMNS}
    return {k: np.concatenate([q[k] for q in parts]) for k in SAMPLE_COLUMNS}


# ------------------------------------------------------------------------------ statistics
def _wilson(k: int, n: int, level: float = 0.95) -> tuple[float, float]:
    """Wilson score interval of ``k`` events in ``n`` samples at ``level`` (``scipy.stats.binomtest``;
    NaN for ``n = 0``)."""
    if n == 0:
        return float("nan"), float("nan")
    ci = scipy.stats.binomtest(int(k), int(n)).proportion_ci(confidence_level=level, method="wilson")
    return float(ci.low), float(ci.high)


def summary(samples: dict[str, np.ndarray], nominal: dict[str, float], settings: dict) -> pd.DataFrame:
    """``tables/monte_carlo.csv``: distribution rows, then event rows (module docstring)."""
    mc = settings["monte_carlo"]
    n = len(samples["sample"])
    rows = []
    for k, (unit, desc) in ensemble.METRICS.items():
        if k == "pair_complex":
            continue
        x = samples[k]
        ok = np.isfinite(x)
        row = {"kind": "distribution", "quantity": k, "unit": unit, "description": desc, "nominal": nominal[k],
               "nan_count": int(n - ok.sum()), "samples": n}
        if ok.any():
            xs = x[ok]
            row.update(mean=float(xs.mean()), std=float(xs.std(ddof=1)) if xs.size > 1 else 0.0,
                       min=float(xs.min()), max=float(xs.max()))
            for q, v in zip(QUANTILES, np.quantile(xs, QUANTILES)):
                row[f"p{round(100 * q):02d}"] = float(v)
        rows.append(row)
    limit = float(mc["current_limit_A"])
    events = [("P(complex drivetrain pair)", "an oscillatory electromechanical pair (pair_complex = 1)",
               samples["pair_complex"] == 1),
              (f"P(peak current > {limit:g} A)", "peak_current_A above studies.monte_carlo.current_limit_A",
               samples["peak_current_A"] > limit),
              (f"P(pair damping ratio < {ZETA_LOW:g})", "pair_zeta below 0.5 (lightly damped)",
               samples["pair_zeta"] < ZETA_LOW)]
    for name, desc, hit in events:
        k = int(hit.sum())
        lo, hi = _wilson(k, n)
        rows.append({"kind": "probability", "quantity": name, "unit": "1", "description": desc,
                     "probability": k / n if n else float("nan"), "ci_low": lo, "ci_high": hi, "count": k, "samples": n})
    df = pd.DataFrame(rows)
    for c in TABLE_COLUMNS:
        if c not in df:
            df[c] = np.nan
    return df[TABLE_COLUMNS]


def sensitivity(samples: dict[str, np.ndarray], settings: dict) -> pd.DataFrame:
    """Spearman's rank correlation of every result with every varied parameter (first
    ``sensitivity_max`` samples), ranked by ``|rho|`` within each result (1 = moves it most; ties
    in the order of :data:`DRAWN`).  A result that does not vary over the samples (e.g. the
    imaginary parts when no pair is complex) has no ranking and no rows; samples where a result is
    undefined (a bandwidth that never drops) are left out of its correlations."""
    mc = settings["monte_carlo"]
    cap = int(mc["sensitivity_max"])
    tol = tolerances(mc)
    varied = [k for k in DRAWN if tol[k] > 0]
    rows = []
    if not varied or len(samples["sample"]) < 3:
        return pd.DataFrame(rows, columns=["quantity", "parameter", "spearman_rho", "rank"])
    X = {k: samples[k][:cap] for k in varied}
    ranks = {k: pd.Series(x).rank().to_numpy() for k, x in X.items()}
    for res in RESULTS:
        y = samples[res][:cap]
        ok = np.isfinite(y)
        if ok.sum() < 3 or np.ptp(y[ok]) == 0:
            continue
        yr = pd.Series(y[ok]).rank().to_numpy()
        out = []
        for k in varied:
            xr = ranks[k] if ok.all() else pd.Series(X[k][ok]).rank().to_numpy()
            out.append((k, float(np.corrcoef(xr, yr)[0, 1])))
        out.sort(key=lambda kv: (-abs(kv[1]), DRAWN.index(kv[0])))
        for r, (k, rho) in enumerate(out, 1):
            rows.append({"quantity": res, "parameter": PARAMETER_LABEL.get(k, k), "spearman_rho": rho, "rank": r})
    return pd.DataFrame(rows, columns=["quantity", "parameter", "spearman_rho", "rank"])


#: how the sensitivity table names a drawn parameter
PARAMETER_LABEL = {"Kt": "Kt (with Kv)"}


def nominal_metrics(p: model.Parameters, settings: dict) -> dict[str, float]:
    table = pd.DataFrame({k: [float(getattr(p.battery if k in ("Voc", "Rs", "Rth", "Cth", "Qnom_Ah") else p.drivetrain, k))]
                          for k in SWEEP_COLUMNS})
    return {k: float(v[0]) for k, v in _metrics(p, table, settings).items()}


def compute(p: model.Parameters, settings: dict):
    """``(summary, samples table, sensitivity)`` with every shard computed here (``shards`` of
    them, in order: the same numbers as the pipeline's shard jobs)."""
    count = int(settings["monte_carlo"]["shards"])
    return summarise(p, settings, _join([compute_shard(p, settings, i, count) for i in range(count)]))


def summarise(p: model.Parameters, settings: dict, samples: dict[str, np.ndarray]):
    """``(summary, samples table, sensitivity)`` from the merged samples (module docstring)."""
    mc = settings["monte_carlo"]
    if len(samples["sample"]) != int(mc["samples"]) or np.any(samples["sample"] != np.arange(int(mc["samples"]))):
        raise ValueError(f"monte_carlo: the shards hold {len(samples['sample'])} samples, expected "
                         f"{mc['samples']} in order (stale shard files?)")
    nominal = nominal_metrics(p, settings)
    rows = int(mc["samples_table_max"])
    table = pd.DataFrame({k: v[:rows] for k, v in samples.items()})
    table["sample"] = table["sample"].astype(np.int64)
    return summary(samples, nominal, settings), table, sensitivity(samples, settings)


# ------------------------------------------------------------------------------ figures
HIST = ["pair_zeta", "pair_wn_rad_s", "pole_rc", "bw_voc_wm_rad_s", "bw_tload_wm_rad_s", "peak_current_A",
        "vterm_sag_V", "speed_drop_rad_s"]


def figure(samples: pd.DataFrame, summary_df: pd.DataFrame, settings: dict):
    fig, axes = new_figure(2, 4, size=(15, 6.5), layout=None)     # fixed layout: one draw, not two
    fig.subplots_adjust(left=0.05, right=0.98, bottom=0.09, top=0.92, wspace=0.3, hspace=0.32)
    dist = summary_df.set_index("quantity")
    limit = float(settings["monte_carlo"]["current_limit_A"])
    for ax, k in zip(axes.flat, HIST):
        x = samples[k].to_numpy()
        x = x[np.isfinite(x)]
        ax.hist(x, bins=60, color="tab:blue", alpha=0.75)
        ax.axvline(dist.loc[k, "nominal"], color="k", lw=1.2, label="nominal")
        for q, ls in (("p05", ":"), ("p95", ":")):
            ax.axvline(dist.loc[k, q], color="tab:red", lw=1.0, ls=ls, label="5 % / 95 %" if q == "p05" else None)
        if k == "peak_current_A":
            ax.axvline(limit, color="tab:orange", lw=1.5, ls="--", label=f"limit {limit:g} A")
        if k == "pair_zeta":
            ax.axvline(1.0, color="0.5", lw=1.0, ls="--", label="1: complex pair below")
        ax.set_xlabel(f"{k} [{ensemble.METRICS[k][0]}]")
        ax.set_ylabel("samples")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7)
    n, total = len(samples), int(summary_df["samples"].iloc[0])
    # name the subset only when the histograms are one ("16384 samples (histograms of the first 16384)" said nothing)
    shown = f" (histograms of the first {n})" if n < total else " (histograms of all of them)"
    fig.suptitle(f"Monte Carlo tolerances: {total} samples{shown}", fontsize=11)
    return fig


def sensitivity_figure(sens: pd.DataFrame):
    fig, axes = new_figure(1, 1, size=(9, 6), layout=None)
    fig.subplots_adjust(left=0.17, right=0.98, bottom=0.16, top=0.94)
    ax = axes[0, 0]
    if sens.empty:
        ax.text(0.5, 0.5, "no parameter varies (every tolerance is 0)", ha="center", va="center")
        return fig
    piv = sens.pivot(index="quantity", columns="parameter", values="spearman_rho")
    piv = piv.loc[[r for r in RESULTS if r in piv.index],
                  [c for c in (PARAMETER_LABEL.get(k, k) for k in DRAWN) if c in piv.columns]]
    im = ax.imshow(piv.to_numpy(), cmap="RdBu_r", vmin=-1, vmax=1, aspect="auto")
    ax.set_xticks(range(piv.shape[1]), piv.columns, rotation=45, ha="right", fontsize=8)
    ax.set_yticks(range(piv.shape[0]), piv.index, fontsize=8)
    for i in range(piv.shape[0]):
        for j in range(piv.shape[1]):
            v = piv.iat[i, j]
            ax.text(j, i, f"{v:.2f}", ha="center", va="center", fontsize=6, color="w" if abs(v) > 0.6 else "k")
    fig.colorbar(im, ax=ax, label="Spearman rank correlation")
    ax.set_title("Which parameter's tolerance moves each result (rank correlation over the samples)", fontsize=10)
    return fig


def main(config: dict, outputs: dict, config_text: str | None = None, shards: list[str] | None = None) -> None:
    p = model.Parameters.from_config(config)
    settings = STUDY.settings(config)
    mc = settings["monte_carlo"]
    head = max(int(mc["samples_table_max"]), int(mc["sensitivity_max"]))
    if shards is None:
        summ, table, sens = compute(p, settings)
    else:   # parameters only as far as the samples table and sensitivities use them (1e8 samples: ~14 GB, not ~22)
        summ, table, sens = summarise(p, settings, load_columns(shards, SAMPLE_COLUMNS, head, SWEEP_COLUMNS))
    write_csv(summ, outputs["table"])
    write_csv(table, outputs["samples"])
    write_csv(sens, outputs["sensitivity"])
    save_figure(figure(table, summ, settings), outputs["fig"])
    save_figure(sensitivity_figure(sens), outputs["fig_sensitivity"])


def run_shard(config: dict, index: int, count: int, path: str) -> None:
    """The pipeline's shard job: compute shard ``index`` of ``count`` and save it to ``path``."""
    p = model.Parameters.from_config(config)
    settings = STUDY.settings(config)
    if count != int(settings["monte_carlo"]["shards"]):
        raise ValueError(f"shard count {count} != studies.monte_carlo.shards = {settings['monte_carlo']['shards']}")
    save_columns(compute_shard(p, settings, index, count), path)


if __name__ == "__main__":  # python -m studies.monte_carlo --help
    from studies import cli

    raise SystemExit(cli.main(STUDY))
