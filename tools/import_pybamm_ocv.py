"""Write data/ocv/chen2020_cell.csv: the open-circuit voltage of PyBaMM's Chen2020 cell (LG M50,
NMC811 / graphite-SiOx) against state of charge, from PyBaMM's own electrode OCP functions.

    pip install -c constraints.txt -e ".[test]"      # pybamm is a test extra
    python tools/import_pybamm_ocv.py [--points 201]

SOC is the cell's, between the stoichiometries PyBaMM's electrode state-of-health solver gives for
its voltage window (``pybamm.lithium_ion.get_min_max_stoichiometries``: SOC 0 at the lower cut-off
2.5 V, SOC 1 at the upper 4.2 V); ``OCV(SOC) = U_p(y(SOC)) - U_n(x(SOC))`` with the stoichiometries
linear in SOC.  The pipeline reads the CSV; it never imports pybamm.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

OUT = Path(__file__).resolve().parents[1] / "data" / "ocv" / "chen2020_cell.csv"


def main(points: int) -> None:
    os.environ.setdefault("PYBAMM_DISABLE_TELEMETRY", "true")
    try:
        import numpy as np
        import pybamm
    except ImportError as e:                                  # pragma: no cover - depends on the extra
        raise SystemExit(f"tools/import_pybamm_ocv.py needs pybamm (pip install -e '.[test]'): {e}")
    pv = pybamm.ParameterValues("Chen2020")
    x0, x100, y100, y0 = (float(v) for v in pybamm.lithium_ion.get_min_max_stoichiometries(pv))
    up, un = pv["Positive electrode OCP [V]"], pv["Negative electrode OCP [V]"]
    soc = np.linspace(0.0, 1.0, points)
    ocv = [float(pv.evaluate(up(pybamm.Scalar(y0 - s * (y0 - y100))))) -
           float(pv.evaluate(un(pybamm.Scalar(x0 + s * (x100 - x0))))) for s in soc]
    lines = [
        "# Open-circuit voltage of one cell against its state of charge (tools/import_pybamm_ocv.py)",
        f"# source: PyBaMM {pybamm.__version__}, ParameterValues('Chen2020') (Chen et al. 2020, J. Electrochem. Soc. 167 080534),",
        "#   OCV = 'Positive electrode OCP [V]'(y) - 'Negative electrode OCP [V]'(x), x and y linear in SOC between",
        f"#   get_min_max_stoichiometries: x0 = {x0:.10g}, x100 = {x100:.10g}, y100 = {y100:.10g}, y0 = {y0:.10g}",
        f"# nominal capacity {float(pv['Nominal cell capacity [A.h]']):g} Ah; cut-offs "
        f"{float(pv['Lower voltage cut-off [V]']):g} V and {float(pv['Upper voltage cut-off [V]']):g} V",
        "# PyBaMM is BSD-3-Clause licensed",
        "soc,ocv_V",
    ] + [f"{s!r},{v!r}" for s, v in zip(soc.tolist(), ocv)]
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text("\n".join(lines) + "\n")
    print(OUT)


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--points", type=int, default=201, help="SOC samples from 0 to 1 (default 201)")
    main(ap.parse_args().points)
