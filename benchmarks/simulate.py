"""Benchmark: model.core.simulate and model.analysis.energy against python-control, in one process.

    python benchmarks/simulate.py [--steps N] [--nonlinear-steps M]

Prints wall times and the ratio to python-control's ``forced_response`` on the same system,
grid and inputs, and the largest difference between the two trajectories; then the nonlinear
path (the nonlinear battery with constant parameters composed with the drivetrain, integrated by
``solve_ivp``) against the exact LTI simulation of the same step, with its error; then the exact
kernels' float64-only (double-double) path against the default one (``np.longdouble`` where it is
x87 extended), interleaved in one process, for 1e6 steps and a short run.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from _common import best, machine  # noqa: I001  (first: sets the BLAS threads before numpy loads)
import control as ct
import numpy as np

import model
from model.analysis import energy
from model.core import zoh
from studies.settings import load_parameters


def main(n: int = 1_000_000) -> None:
    p = load_parameters(Path(__file__).resolve().parents[1] / "config" / "paper.yaml")
    sys_ = model.unified(p, "paper", extended=True)
    t = np.linspace(0.0, n * 1e-4, n + 1)
    u = model.step_inputs(t, 400.0, 0.0, 50.0, t[n // 2])
    x0 = model.initial_state_vector(p)
    t_ours, sim = best(lambda: model.simulate(sys_, t, u, x0), repeat=5)
    t_ct, ref = best(lambda: ct.forced_response(ct.c2d(sys_.ct, 1e-4, "zoh"), T=t, U=u.T, X0=x0), repeat=1)
    t_en, _ = best(lambda: energy.energies(sim, p, "paper"))
    diff = max(np.max(np.abs(want - got) / (np.abs(want).max(axis=0) + 1e-300))
               for want, got in ((ref.states.T, sim.x), (ref.outputs.T, sim.y)))
    print(machine())
    print(f"steps: {n} (unified model, extended outputs, dt = 1e-4 s, a load step half way)")
    print(f"model.core.simulate            {t_ours:8.3f} s   (best of 5)")
    print(f"control.forced_response   {t_ct:8.3f} s   ({t_ct / t_ours:.0f}x: model.core.simulate is that many times faster;"
          f" target >= 50x)")
    print(f"model.analysis.energy.energies     {t_en:8.3f} s")
    print(f"max relative difference   {diff:.2e}   (states and outputs, against forced_response; target <= 1e-9)")


def nonlinear(n: int = 6_000) -> None:
    """The same load step through the nonlinear path, against the exact LTI one."""
    from model.core import subsystems
    from model.core.statespace import EXTRA_OUTPUT_SIGNALS, UNIFIED_CONNECTIONS, UNIFIED_INPUTS, UNIFIED_OUTPUTS

    p = load_parameters(Path(__file__).resolve().parents[1] / "config" / "paper.yaml")
    lti = model.unified(p, "paper", extended=True)
    nl = model.compose([subsystems.nonlinear_battery(p, "paper"), subsystems.drivetrain(p)], UNIFIED_CONNECTIONS,
                       UNIFIED_INPUTS, dict(UNIFIED_OUTPUTS, **EXTRA_OUTPUT_SIGNALS), states=model.STATES)
    t = np.linspace(0.0, n * 1e-3, n + 1)
    u = model.step_inputs(t, 400.0, 10.0, 60.0, t[n // 6])
    x0, _ = model.equilibrium(lti, u[0], {"SOC": 1.0})
    t_lti, exact = best(lambda: model.simulate(lti, t, u, x0))
    t_nl, sim = best(lambda: model.simulate(nl, t, u, x0), repeat=1)
    err = max(np.max(np.abs(sim[k] - exact[k])) / np.ptp(exact[k]) for k in ("ia", "wm", "Vterm"))
    print(f"nonlinear steps: {n}")
    print(f"model.core.simulate, LTI (exact ZOH)       {t_lti:8.3f} s")
    print(f"model.core.simulate, nonlinear (Radau)     {t_nl:8.3f} s   (ratio {t_nl / t_lti:6.1f}x the exact LTI run, "
          f"{sim.meta['nfev']} rhs evaluations)")
    print(f"max error relative to the excursion   {err:.2e}   (rtol {sim.meta['rtol']:g})")


def float64_path(n: int = 1_000_000, short: int = 10_000, rounds: int = 5) -> None:
    """``model.core.zoh.FLOAT64_ONLY = True`` against the default arithmetic on the benchmark's run."""
    p = load_parameters(Path(__file__).resolve().parents[1] / "config" / "paper.yaml")
    sys_ = model.unified(p, "paper", extended=True)
    x0 = model.initial_state_vector(p)
    print(f"exact kernels: default arithmetic {'np.longdouble' if zoh.extended_precision() else 'double-double'}")
    for steps in (n, short):
        t = np.linspace(0.0, steps * 1e-4, steps + 1)
        u = model.step_inputs(t, 400.0, 0.0, 50.0, t[steps // 2])
        times = {False: [], True: []}
        sims = {}
        for _ in range(rounds):                  # interleaved: the machine's load hits both alike
            for forced in (False, True):
                zoh.FLOAT64_ONLY = forced
                dt, sims[forced] = best(lambda: model.simulate(sys_, t, u, x0), repeat=3)
                times[forced].append(dt)
        zoh.FLOAT64_ONLY = None
        t_def, t_f64 = min(times[False]), min(times[True])
        ref, got = sims[False].x, sims[True].x
        ulps = np.max(np.abs(got - ref) / np.spacing(np.abs(ref)), axis=0)
        rel = np.max(np.abs(got - ref), axis=0) / np.abs(ref - ref[0]).max(axis=0)
        print(f"steps: {steps}: default {t_def:8.4f} s, float64 only {t_f64:8.4f} s   (ratio {t_f64 / t_def:.2f})")
        print(f"  largest difference per state {list(sims[False].states)}: {', '.join(f'{v:.0f}' for v in ulps)} ulps"
              f" of the value, {', '.join(f'{v:.1e}' for v in rel)} of the excursion")


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--steps", type=int, default=1_000_000, help="steps of the LTI run (default 1000000)")
    ap.add_argument("--nonlinear-steps", type=int, default=6_000, help="samples of the nonlinear run (default 6000)")
    args = ap.parse_args()
    main(args.steps)
    nonlinear(args.nonlinear_steps)
    float64_path(args.steps)
