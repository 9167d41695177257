"""Benchmark: the claims audit (``studies.claims.compute``) at the paper's parameters, timed against a
reference computation in the same process.

    python benchmarks/claims.py [--config config/paper.yaml] [--repeat 3]

The reference is one simulation of the configured load step (``studies.common.step_simulation``:
``model.core.simulate`` of the unified model, paper formulation, on the configured grid).  The script
prints both wall times (best of ``--repeat``) and their ratio.  The ratio is the number to compare
across machines and runs: on a busy machine both times grow together, so it moves much less than the
absolute times.  (The tests assert no wall-clock duration; this script replaces that check.)
"""

from __future__ import annotations

import argparse
from pathlib import Path

from _common import ROOT, best, machine  # noqa: I001  (first: sets the BLAS threads before numpy loads)
from studies import claims, common


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter,
                                 epilog="Prints the time of studies.claims.compute, the time of one model.core.simulate "
                                        "of the configured load step, and their ratio.")
    ap.add_argument("--config", default=str(ROOT / "config" / "paper.yaml"),
                    help="pipeline config whose parameters and study settings are used (default: %(default)s)")
    ap.add_argument("--repeat", type=int, default=3, help="repetitions, best time kept (default: %(default)s)")
    args = ap.parse_args(argv)
    if args.repeat < 1:
        ap.error("--repeat must be >= 1")

    config = common.load_config(args.config)
    p, settings = common.parameters(config), config["studies"]
    s = common.step_settings(config, "step_load")
    claims.compute(p, settings)                     # warm-up: imports, caches of the libraries
    t_ref, _ = best(lambda: common.step_simulation(p, "paper", s), args.repeat)
    t_claims, _ = best(lambda: claims.compute(p, settings), args.repeat)
    n = int(round(float(s["horizon_s"]) / float(s["dt_s"])))
    rows = len(claims.compute(p, settings))
    print(machine())
    print(f"code: {Path(claims.__file__).parent}; config: {args.config}; best of {args.repeat}")
    print(f"{f'reference: one load-step model.core.simulate ({n} steps)':52s} {t_ref:9.4f} s")
    print(f"{f'studies.claims.compute ({rows} rows)':52s} {t_claims:9.4f} s")
    print(f"{'ratio compute / reference':52s} {t_claims / t_ref:9.1f} x")


if __name__ == "__main__":
    main()
