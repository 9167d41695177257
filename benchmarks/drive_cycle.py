"""Benchmark: one vehicle on one drive cycle in closed loop (issue 12: at least 100x real time).

    python benchmarks/drive_cycle.py [--vehicle bolt] [--cycle udds] [--repeat 3]

Prints the wall time of :func:`model.vehicle.drive_cycle.run` (best of ``--repeat``) and the ratio to real
time (cycle duration / wall time, as NNx; the issue asks >= 100x: UDDS, 1369 s, in at most 14 s),
then the same run at much tighter tolerances (rtol 1e-7, atol 1e-4 x the default) and the
relative differences of the table's quantities: the accuracy the default tolerances
(:data:`model.vehicle.drive_cycle.RTOL` = 1e-3, :data:`model.vehicle.drive_cycle.ATOL` per state) buy.
"""

from __future__ import annotations

import argparse

from _common import best, machine  # noqa: I001  (first: sets the BLAS threads before numpy loads)
import numpy as np

from model.vehicle import drive_cycle as dc
from studies import drive_cycles as study

KEYS = ("distance_m", "speed_error_rms_m_s", "speed_error_max_m_s", "battery_current_max_A", "soc_end",
        "wheel_energy_positive_J", "battery_energy_out_J", "battery_energy_in_J", "friction_brake_energy_J",
        "energy_balance_residual_rel")


def main(vehicle: str = "bolt", cycle: str = "udds", repeat: int = 3) -> None:
    st = study.vehicle_setup(vehicle)
    t, v = study.load_cycle(cycle)
    wall, sim = best(lambda: dc.run(st, t, v), repeat=repeat)
    m = dc.metrics(st, sim)
    duration = float(t[-1] - t[0])
    print(machine())
    print(f"{vehicle} on {cycle}: {duration:.0f} s of driving, {sim.t.size} output samples, "
          f"{m['solver_nfev']} right-hand-side calls (Radau, rtol {dc.RTOL:g}, atol {list(dc.ATOL)})")
    print(f"model.vehicle.drive_cycle.run   {wall:8.3f} s   {duration / wall:.0f}x real time (target >= 100x; best of {repeat})")
    tight_wall, tight = best(lambda: dc.run(st, t, v, rtol=1e-7, atol=np.array(dc.ATOL) * 1e-4), repeat=1)
    mt = dc.metrics(st, tight)
    print(f"tight run (rtol 1e-7)   {tight_wall:8.3f} s   {duration / tight_wall:.0f}x real time")
    print(f"{'quantity':32s} {'default':>14s} {'tight':>14s} {'rel. diff':>10s}")
    for k in KEYS:
        d = (m[k] - mt[k]) / abs(mt[k]) if mt[k] else m[k] - mt[k]
        print(f"{k:32s} {m[k]:14.7g} {mt[k]:14.7g} {d:10.1e}")


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--vehicle", default="bolt", choices=["bolt", "model3"])
    ap.add_argument("--cycle", default="udds", choices=["udds", "hwfet"])
    ap.add_argument("--repeat", type=int, default=3)
    a = ap.parse_args()
    main(a.vehicle, a.cycle, a.repeat)
