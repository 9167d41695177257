"""Claims audit, Section 6.4.1 (the battery reshapes the eigenstructure): 6.4.1-a to 6.4.1-c.

The drivetrain poles of ``drivetrain_only``, ``drivetrain_only(include_Rs=True)`` and the unified
model, matched, so that each pole displacement is attributed to ``Rs`` or to the ``Rth || Cth``
dynamics.
"""

from __future__ import annotations

import itertools
import math

import numpy as np

from .shared import (ALTERED_SHIFT, CONTRADICTED, INTERACTION_SHIFT, NOT_TESTABLE, PARTLY, REPRODUCED,
                     WEAK_INTERACTION_SHIFT, Claim, Context, g, poles_str)

SECTION = "6.4.1"




def _match(a: np.ndarray, b: np.ndarray) -> list[tuple[complex, complex]]:
    """Pairs (a_i, b_j) minimising the total distance (small sets: all permutations)."""
    best = min(itertools.permutations(range(len(b))), key=lambda perm: sum(abs(a[i] - b[j]) for i, j in enumerate(perm)))
    return [(a[i], b[j]) for i, j in enumerate(best)]


def _shift(a: np.ndarray, b: np.ndarray) -> tuple[float, float]:
    """(max relative |shift| |b - a|/|a|, total |shift|) between matched pole sets."""
    pairs = _match(a, b)
    return max(abs(y - x) / abs(x) for x, y in pairs), sum(abs(y - x) for x, y in pairs)


def claims(c: Context) -> list[Claim]:
    rows = []
    dt, dtrs, uni = c.modes_dt.drivetrain_poles, c.modes_dt_rs.drivetrain_poles, c.modes.drivetrain_poles
    rel_total, abs_total = _shift(dt, uni)
    _, abs_rs = _shift(dt, dtrs)
    rel_rc, abs_rc = _shift(dtrs, uni)
    rs_share = abs_rs / (abs_rs + abs_rc) if abs_rs + abs_rc > 0 else math.nan
    n_complex_dt, n_complex_uni = len(c.modes_dt.complex_dynamic), len(c.modes.complex_dynamic)
    attribution = (f"of the total displacement {g(abs_rs)} 1/s comes from Rs alone (drivetrain_only -> "
                   f"include_Rs) and {g(abs_rc)} 1/s from the Rth||Cth dynamics (share of Rs "
                   f"{g(100 * rs_share)} %)")
    rows.append(Claim(
        "6.4.1-a", "6.4.1", "Coupling the Thevenin battery through the terminal voltage fundamentally alters the "
        "eigenstructure of the plant.",
        f"max relative displacement |lambda_unified - lambda_drivetrain_only| / |lambda_drivetrain_only| of the "
        f"matched drivetrain poles >= {ALTERED_SHIFT} (the order also rises from 2 to 4)",
        rel_total, ALTERED_SHIFT, REPRODUCED if rel_total >= ALTERED_SHIFT else CONTRADICTED, "both",
        f"drivetrain poles {poles_str(dt)} ({n_complex_dt} complex) -> {poles_str(uni)} ({n_complex_uni} complex), "
        f"max relative shift {g(rel_total)}; {attribution}."))

    if rel_rc >= INTERACTION_SHIFT:
        v = REPRODUCED
    elif rel_rc >= WEAK_INTERACTION_SHIFT:
        v = PARTLY
    else:
        v = CONTRADICTED
    ec = c.modes.electrochemical
    rows.append(Claim(
        "6.4.1-b", "6.4.1", "The electrochemical RC mode introduces a slow pole that interacts with the "
        "electromechanical modes (battery dynamics reshape the drivetrain's damping).",
        f"max relative displacement of the drivetrain poles caused by the Rth||Cth dynamics alone "
        f"(drivetrain_only(include_Rs=True) -> unified) >= {INTERACTION_SHIFT} (reproduced), >= "
        f"{WEAK_INTERACTION_SHIFT} (partly), else contradicted",
        rel_rc, INTERACTION_SHIFT, v, "both",
        f"slow pole {g(float(ec['real']))} 1/s; drivetrain poles {poles_str(dtrs)} with Rs only -> "
        f"{poles_str(uni)} unified (relative shift {g(rel_rc)}); {attribution}."))

    rows.append(Claim(
        "6.4.1-c", "6.4.1", "Such eigenstructure-level interpretation is not explicitly provided in prior EV "
        "subsystem-focused modelling studies.",
        "not testable: a statement about the literature, not about the model", None, None, NOT_TESTABLE, "both",
        "No model quantity decides it."))
    return rows

