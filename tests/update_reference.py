"""Regenerate the golden reference tables from a pipeline run with config/paper.yaml.

    snakemake --cores 2 && python tests/update_reference.py results

Only do this for an intended change of results, and say why in the commit message:
tests/test_golden.py fails whenever the pipeline's numbers move from these files.  The tables
copied are the ones the studies declare ``golden=True`` (studies/registry.py).
"""

import shutil
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from studies import registry  # noqa: E402

if __name__ == "__main__":
    root = Path(sys.argv[1])
    dst = Path(__file__).resolve().parent / "reference"
    dst.mkdir(exist_ok=True)
    for stem, output in registry.tables().items():
        if output.golden:
            shutil.copyfile(root / output.path, dst / f"{stem}.csv")
            print(f"{root / output.path} -> {dst / stem}.csv")
