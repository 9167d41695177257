"""Benchmark: model.simulate and model.energy against python-control, in one process.

    python benchmarks/simulate.py [n_steps]

Prints wall times and the ratio to python-control's ``forced_response`` on the same system,
grid and inputs, and the largest difference between the two trajectories.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import control as ct
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
import model  # noqa: E402
from model import energy  # noqa: E402


def best(f, repeat=3):
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = f()
        times.append(time.perf_counter() - t0)
    return min(times), out


def main(n: int = 100_000) -> None:
    p = model.load_parameters(Path(__file__).resolve().parents[1] / "config" / "paper.yaml")
    sys_ = model.unified(p, "paper", extended=True)
    t = np.linspace(0.0, n * 1e-4, n + 1)
    u = model.step_inputs(t, 400.0, 0.0, 50.0, t[n // 2])
    x0 = model.initial_state_vector(p)
    t_ours, sim = best(lambda: model.simulate(sys_, t, u, x0))
    t_ct, ref = best(lambda: ct.forced_response(ct.c2d(sys_, 1e-4, "zoh"), T=t, U=u.T, X0=x0), repeat=1)
    t_en, _ = best(lambda: energy.energies(sim, p, "paper"))
    diff = np.max(np.abs(ref.states.T - sim.x) / (np.abs(sim.x).max(axis=0) + 1e-300))
    print(f"steps: {n}")
    print(f"model.simulate            {t_ours:8.3f} s")
    print(f"control.forced_response   {t_ct:8.3f} s   (ratio {t_ct / t_ours:5.2f}x slower)")
    print(f"model.energy.energies     {t_en:8.3f} s")
    print(f"max relative difference   {diff:.2e}")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 100_000)
