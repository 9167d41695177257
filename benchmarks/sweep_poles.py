"""Benchmark: model.sweep_poles (batched, closed-form cubic) against a python-control loop, in one process.

    python benchmarks/sweep_poles.py [--sets N] [--loop M] [--mode-sets K] [--mode-loop L]

Draws N parameter sets (every parameter uniform within +/-50 % of the paper's value, La over
1.5 decades so that a share of the sets has a complex pair), times ``model.sweep_poles`` on all of
them, times the python-control loop (``model.unified(p).poles()`` per set) on M of them, and prints
both, the ratio (loop time per set x N over the batched time) and the largest relative difference
of the eigenvalues on the M sets.  Then the same for ``model.sweep_modes`` (poles with participation
factors and labels) on the first K sets (default 1e5) against the per-set loop
``model.modes(model.unified(p))`` on L of them: its time, the ratio, and the agreement (labels
identical, largest relative eigenvalue difference) on the L sets.
"""

from __future__ import annotations

import argparse
import time
import warnings

from _common import machine  # noqa: I001  (first: sets the BLAS threads before numpy loads)
import numpy as np
import pandas as pd

import model
from model.core.parameters import PAPER


def table(n: int, seed: int = 0) -> pd.DataFrame:
    rng = np.random.default_rng(seed)
    cols = {k: v * rng.uniform(0.5, 1.5, n) for sec in ("battery", "drivetrain") for k, v in PAPER[sec].items()}
    cols["La"] = PAPER["drivetrain"]["La"] * 10 ** rng.uniform(-0.5, 1.0, n)
    cols["Kv"] = cols["Kt"]               # a lossless machine (Kt = Kv): no warning per set
    return pd.DataFrame(cols)


def main(n: int, m: int, n_modes: int = 100_000, m_modes: int = 500) -> None:
    df = table(n)
    times = []
    for _ in range(3):
        t0 = time.perf_counter()
        poles = model.sweep_poles(df)
        times.append(time.perf_counter() - t0)
    t_batch = min(times)
    base = model.Parameters.paper()
    idx = np.linspace(0, n - 1, m).astype(int)
    worst = 0.0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", model.ParameterWarning)
        t0 = time.perf_counter()
        ref = [model.unified(base.replace(**{k: float(df[k].iat[i]) for k in df.columns})).poles() for i in idx]
        t_loop = (time.perf_counter() - t0) / m
    for i, lam in zip(idx, ref):
        lam = lam[np.lexsort((lam.imag, lam.real))]
        scale = np.maximum(np.abs(lam), np.abs(lam).max() * 1e-300)
        worst = max(worst, float(np.max(np.abs(lam - poles[i]) / np.where(scale > 0, scale, 1.0))))
    # reference 2: numpy's batched LAPACK eigvals on the same 4x4 matrices (built once, not timed)
    from types import SimpleNamespace

    from model.core.interconnect import interconnect_matrices
    from model.core.statespace import STATES, UNIFIED_CONNECTIONS, UNIFIED_INPUTS
    from model.core.subsystems import BATTERY_SIGNALS, DRIVETRAIN_SIGNALS, battery_matrices, drivetrain_matrices

    b = SimpleNamespace(Rs=df["Rs"].to_numpy(), Rth=df["Rth"].to_numpy(), Cth=df["Cth"].to_numpy(),
                        Qnom=3600.0 * df["Qnom_Ah"].to_numpy())
    d = SimpleNamespace(**{k: df[k].to_numpy() for k in ("Ra", "La", "Kt", "Kv", "Jeq", "Beq")})
    A, _, _ = interconnect_matrices([("battery", *BATTERY_SIGNALS, battery_matrices(b)),
                                     ("drivetrain", *DRIVETRAIN_SIGNALS, drivetrain_matrices(d))],
                                    UNIFIED_CONNECTIONS, UNIFIED_INPUTS, STATES)
    t0 = time.perf_counter()
    lam_np = np.linalg.eigvals(A)
    t_np = time.perf_counter() - t0
    lam_np = np.take_along_axis(lam_np, np.lexsort((lam_np.imag, lam_np.real), axis=1), axis=1)
    dev_np = float(np.max(np.abs(lam_np - poles) / np.maximum(np.abs(lam_np), 1e-12)))
    complex_share = float(np.mean(np.abs(poles.imag).max(axis=1) > 0))
    print(machine())
    print(f"parameter sets: {n} ({complex_share:.0%} with a complex pair)")
    print(f"model.sweep_poles                 {t_batch:8.3f} s")
    print(f"python-control loop (per set)     {t_loop * 1e6:8.1f} us   -> {t_loop * n:8.1f} s for {n} sets "
          f"({t_loop * n / t_batch:.0f}x the batched sweep)")
    print(f"numpy.linalg.eigvals, batched     {t_np:8.3f} s   ({t_np / t_batch:.1f}x the batched sweep; "
          f"max relative difference {dev_np:.2e}, zero poles compared absolutely at 1e-12)")
    print(f"max relative eigenvalue difference on {m} sets: {worst:.2e}")
    modes_benchmark(df.iloc[:n_modes].reset_index(drop=True), m_modes)


def modes_benchmark(df: pd.DataFrame, m: int) -> None:
    """model.sweep_modes on every row of ``df`` against the per-set ``model.analysis.modes`` loop on ``m`` rows."""
    from _common import best

    n = len(df)
    t_batch, got = best(lambda: model.sweep_modes(df))
    base = model.Parameters.paper()
    idx = np.linspace(0, n - 1, m).astype(int)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", model.ParameterWarning)
        t0 = time.perf_counter()
        ref = [model.modes(model.unified(base.replace(**{k: float(df[k].iat[i]) for k in df.columns})))
               for i in idx]
        t_loop = (time.perf_counter() - t0) / m
    sets = got.groupby("set")
    same_labels, worst = True, 0.0
    for i, r in zip(idx, ref):
        g = sets.get_group(i)
        same_labels &= g["mode"].tolist() == r["mode"].tolist()
        a, b = (x["real"].to_numpy() + 1j * x["imag"].to_numpy() for x in (g, r))
        worst = max(worst, float(np.max(np.abs(a - b) / np.maximum(np.abs(b), 1e-12))))
    print(f"model.sweep_modes ({n} sets)      {t_batch:8.3f} s   (poles, participation factors, labels)")
    print(f"model.analysis.modes loop (per set)        {t_loop * 1e6:8.1f} us   -> {t_loop * n:8.1f} s for {n} sets "
          f"({t_loop * n / t_batch:.0f}x the batched sweep)")
    print(f"on {m} sets: labels {'identical' if same_labels else 'DIFFERENT'}, max relative eigenvalue "
          f"difference {worst:.2e}")


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sets", type=int, default=1_000_000, help="parameter sets of the batched sweep (default 1e6)")
    ap.add_argument("--loop", type=int, default=2_000, help="sets of the python-control loop (default 2000)")
    ap.add_argument("--mode-sets", type=int, default=100_000,
                    help="parameter sets of the batched model.sweep_modes (default 1e5; at most --sets)")
    ap.add_argument("--mode-loop", type=int, default=500, help="sets of the per-set model.analysis.modes loop (default 500)")
    args = ap.parse_args()
    main(args.sets, args.loop, min(args.mode_sets, args.sets), args.mode_loop)
