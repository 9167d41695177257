"""Golden-file regression: the pipeline's key tables at the paper's parameters equal the committed
reference tables in tests/reference/ (numbers to 1e-6 of the value or of the column's
largest magnitude, text exactly).

The physics tests prove the numbers right; this test proves they did not move.  After an
intended change, regenerate with tests/update_reference.py and say why in the commit.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from conftest import REPO
from studies import registry

REFERENCE = REPO / "tests" / "reference"
#: Far above round-off on another CPU (some columns, e.g. dVc/dt right after the step, are
#: differences of 400 V values and carry ~1e-10 relative noise), far below any modelling change.
RTOL = 1e-6
#: A column whose reference values are all below this in magnitude is rounding noise (e.g.
#: regen's mirror_deviation_rel: exactly 0 in exact arithmetic, ~1e-15 in float64): it must stay
#: below the floor, not reproduce its noise digit for digit.
NOISE_FLOOR = 1e-10
#: reference files that are not pipeline tables: FASTSim's own results (tools/import_fastsim.py,
#: checked by tests/test_vehicle.py)
NOT_GOLDEN = {"fastsim_reference"}
TABLES = sorted(p.stem for p in REFERENCE.glob("*.csv") if p.stem not in NOT_GOLDEN)


def test_reference_tables_exist():
    assert {"poles", "bandwidth", "step_load", "regen", "claims"} <= set(TABLES)


def test_reference_tables_are_the_declared_golden_tables():
    """The golden list is the studies' declarations (``golden=True``), as tests/update_reference.py copies."""
    assert sorted(registry.golden_tables()) == TABLES


@pytest.mark.parametrize("table", TABLES)
def test_table_matches_reference(pipeline_results, table):
    ref = pd.read_csv(REFERENCE / f"{table}.csv")
    got = pd.read_csv(pipeline_results / "tables" / f"{table}.csv")
    assert list(got.columns) == list(ref.columns)
    assert len(got) == len(ref)
    for col in ref.columns:
        if pd.api.types.is_numeric_dtype(ref[col]) and pd.api.types.is_numeric_dtype(got[col]):
            r = ref[col].to_numpy(float)
            scale = float(np.nanmax(np.abs(r))) if np.isfinite(r).any() else 0.0
            if 0 < scale < NOISE_FLOOR:
                assert np.nanmax(np.abs(got[col].to_numpy(float))) < NOISE_FLOOR, f"{table}.{col}"
                continue
            np.testing.assert_allclose(got[col].to_numpy(float), r, rtol=RTOL, atol=RTOL * scale,
                                       equal_nan=True, err_msg=f"{table}.{col}")
        else:
            assert got[col].astype(str).tolist() == ref[col].astype(str).tolist(), f"{table}.{col}"
