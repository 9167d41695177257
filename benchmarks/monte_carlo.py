"""Benchmark: the Monte Carlo study's samples (model.analysis.ensemble, batched) against the per-set loop of
the project's single-system functions, in one process.

    python benchmarks/monte_carlo.py [--samples N] [--loop M]

Times ``studies.monte_carlo.compute`` on N samples of the paper's config (every block of 1024 as a
batch, then the statistics), and the reference on M of the same samples: per set, ``model.unified``,
``model.bandwidth`` twice, ``model.equilibrium``, ``model.core.simulate`` of the load step at dt = 1e-4 s
and ``model.analysis.transient.step_metrics``.  Prints both, the ratio (loop time per set x N over the
batched time, as NNx) and the largest relative difference of the bandwidths, the peak current and
the sag on the M sets.
"""

from __future__ import annotations

import argparse
import time

from _common import machine  # noqa: I001  (first: sets the BLAS threads before numpy loads)
import numpy as np

import model
from model.analysis import transient
from model.analysis.sweeps import SWEEP_COLUMNS
from studies import monte_carlo as mc
from studies import settings as st


def main(n: int, m: int) -> None:
    config = st.merged_config([])
    config["studies"]["monte_carlo"].update(samples=n, shards=1)
    st.check_config(config)
    p = model.Parameters.from_config(config)
    s = mc.STUDY.settings(config)
    mc.compute_shard(p, dict(s, monte_carlo=dict(s["monte_carlo"], samples=mc.BLOCK)), 0, 1)   # warm-up
    t0 = time.perf_counter()
    samples = mc.compute_shard(p, s, 0, 1)
    t_samples = time.perf_counter() - t0
    t0 = time.perf_counter()
    mc.summarise(p, s, samples)
    t_stats = time.perf_counter() - t0
    step = s["step_load"]
    t_step, horizon = float(step["t_step_s"]), float(step["horizon_s"])
    idx = np.linspace(0, n - 1, m).astype(int)
    worst = {"bandwidths": 0.0, "peak_current_A": 0.0, "vterm_sag_V": 0.0}
    t0 = time.perf_counter()
    for i in idx:
        q = p.replace(**{k: float(samples[k][i]) for k in SWEEP_COLUMNS if k != "Kv"},
                      Kv=float(samples["Kv"][i]))
        sys = model.unified(q, "paper", extended=True)
        bw = (model.bandwidth(sys, "Voc", "wm"), model.bandwidth(sys, "T_load", "wm"))
        t = model.time_grid(horizon, 1e-4, [t_step])
        u = model.step_inputs(t, q.battery.Voc, float(step["T_load_before_Nm"]), float(step["T_load_step_Nm"]), t_step)
        x0, _ = model.equilibrium(sys, u[0], {"SOC": 1.0})
        ref = transient.step_metrics(model.simulate(sys, t, u, x0), t_step)
        worst["bandwidths"] = max(worst["bandwidths"], abs(samples["bw_voc_wm_rad_s"][i] / bw[0] - 1),
                                  abs(samples["bw_tload_wm_rad_s"][i] / bw[1] - 1))
        for k in ("peak_current_A", "vterm_sag_V"):
            worst[k] = max(worst[k], abs(samples[k][i] / ref[k] - 1))
    t_loop = (time.perf_counter() - t0) / m
    print(machine())
    print(f"samples: {n} (the paper's config, +/-{s['monte_carlo']['tolerance']} on every parameter)")
    print(f"studies.monte_carlo samples (batched)   {t_samples:8.3f} s   ({t_samples / n * 1e6:.1f} us a sample)")
    print(f"studies.monte_carlo statistics           {t_stats:8.3f} s   (quantiles, probabilities, rank correlations)")
    print(f"per-set loop of model functions          {t_loop * 1e3:8.2f} ms a set -> {t_loop * n:9.1f} s for {n} "
          f"({t_loop * n / t_samples:.0f}x the batched samples)")
    print("max relative difference on {} sets: bandwidths {:.1e}, peak current {:.1e}, sag {:.1e} "
          "(the loop samples at dt = 1e-4 s)".format(m, worst["bandwidths"], worst["peak_current_A"], worst["vterm_sag_V"]))


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--samples", type=int, default=100_000, help="Monte Carlo samples (default 1e5)")
    ap.add_argument("--loop", type=int, default=50, help="sets of the per-set reference loop (default 50)")
    args = ap.parse_args()
    main(args.samples, args.loop)
