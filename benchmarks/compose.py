"""Benchmark: the composed right-hand side against the same loop written by hand (issue 19: at most 1.5x).

    python benchmarks/compose.py [--calls 20000] [--rounds 7]

The drive cycles' closed loop (:func:`model.vehicle.plant.closed_loop`: battery with an OCV curve,
inverter, driver, vehicle drivetrain) is built by :func:`model.core.compose.compose`, whose
right-hand side is :class:`model.core.compose.Wiring` (names resolved once into index arrays, an
evaluation order found once).  The reference below is the same loop written by hand, in the loop's
one order, each part's own functions called directly on positional slices: the code that
``model/plant.py`` (now ``model/vehicle/plant.py``) carried before issue 19, kept here only as the yardstick.  Both are timed
interleaved, in the same process, at the same points (best of ``--rounds``); the ratio is
printed with the largest difference of the two right-hand sides (they agree to the last bit).
"""

from __future__ import annotations

import argparse
import time

from _common import machine  # noqa: I001  (first: sets the BLAS threads before numpy loads)
import numpy as np

from model.vehicle import plant
from studies import drive_cycles as study


def hand_written(st):
    """The closed loop's right-hand side written by hand (states ``CLOSED_LOOP_STATES``, input ``a_ref``)."""
    bat, inv, drv, dtr = plant.closed_loop_parts(st.p, st.vehicle, st.ocv, st.limits, st.formulation)
    fb, hb, fd, hd, ft = bat.f, bat.h, drv.f, drv.h, dtr.f
    ocv = plant.ScalarOCV(st.ocv)
    clip = plant.clip

    def rhs(t, x, u):
        xb, xt, xd = x[0:2], x[2:4], x[4:7]
        ia, wm = x[2], x[3]
        # the parts get numpy arrays, as the composition passes them (the driver's law is then evaluated
        # once for its output and its update at the same point, in both)
        ud = np.array([u[0], wm, ia, ocv(x[1])])
        yd = hd(t, xd, ud)                        # duty_cmd, T_req, T_cmd, T_brake, ...
        duty = clip(yd[0], -1.0, 1.0)
        idc = duty * ia
        ub = np.array([idc])
        yb = hb(t, xb, ub)                         # Vc, SOC, Vterm, OCV
        Va = duty * yb[2]
        return np.concatenate([fb(t, xb, ub), ft(t, xt, np.array([Va, yd[3]])), fd(t, xd, ud)])

    return rhs


def main(calls: int = 20000, rounds: int = 7) -> None:
    st = study.vehicle_setup("bolt")
    composed = st.system.f
    hand = hand_written(st)
    rng = np.random.default_rng(1)
    X = rng.normal(size=(64, 7)) * [1, 0.1, 50, 200, 10, 50, 5] + [0, 0.5, 0, 300, 10, 0, 0]
    U = rng.normal(size=(64, 1))
    diff = max(float(np.max(np.abs(composed(0.0, x, u) - hand(0.0, x, u)))) for x, u in zip(X, U))
    best = {"composed": np.inf, "hand": np.inf}
    reps = max(1, calls // len(X))
    for _ in range(rounds):
        for name, f in (("hand", hand), ("composed", composed)):
            t0 = time.perf_counter()
            for _ in range(reps):
                for x, u in zip(X, U):
                    f(0.0, x, u)
            best[name] = min(best[name], (time.perf_counter() - t0) / (reps * len(X)))
    print(machine())
    print(f"closed loop (bolt): 4 parts, 7 states; {reps * len(X)} calls per round, best of {rounds}")
    print(f"hand-written right-hand side   {best['hand'] * 1e6:8.1f} us per call")
    print(f"composed (model.core.compose)       {best['composed'] * 1e6:8.1f} us per call")
    print(f"ratio composed / hand-written  {best['composed'] / best['hand']:8.2f}x   (target <= 1.5x); "
          f"largest difference {diff:.1e}")


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--calls", type=int, default=20000)
    ap.add_argument("--rounds", type=int, default=7)
    a = ap.parse_args()
    main(a.calls, a.rounds)
