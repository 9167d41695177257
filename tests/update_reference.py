"""Regenerate the golden reference tables from a pipeline run with config/paper.yaml.

    snakemake --cores 2 && python tests/update_reference.py results

Only do this for an intended change of results, and say why in the commit message:
tests/test_golden.py fails whenever the pipeline's numbers move from these files.
"""

import shutil
import sys
from pathlib import Path

TABLES = ("poles", "bandwidth", "step_load", "regen", "startup", "drivetrain_comparison", "claims")

if __name__ == "__main__":
    src = Path(sys.argv[1]) / "tables"
    dst = Path(__file__).resolve().parent / "reference"
    dst.mkdir(exist_ok=True)
    for name in TABLES:
        shutil.copyfile(src / f"{name}.csv", dst / f"{name}.csv")
        print(f"{src / name}.csv -> {dst / name}.csv")
