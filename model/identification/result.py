"""The result of a least-squares fit (:func:`model.identification.identify.fit`): estimates, intervals,
the identifiability verdict per parameter and the diagnostics behind it."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pandas as pd

__all__ = ["Fit"]


@dataclass(frozen=True)
class Fit:
    """Result of :func:`fit`; arrays are per parameter in the order of ``names``, physical units."""

    names: tuple[str, ...]
    estimate: np.ndarray      # physical units
    std: np.ndarray           # standard errors (nan where not identifiable)
    ci_low: np.ndarray        # confidence interval at `level` (nan where not identifiable)
    ci_high: np.ndarray
    identifiable: np.ndarray  # bool
    covariance: np.ndarray    # physical units; nan rows/columns where not identifiable
    residual_rms: float       # RMS of the (weighted) residuals at the estimate
    dof: int                  # residuals minus fitted parameters
    level: float
    success: bool
    message: str
    nfev: int
    #: relative half-width of the interval before the identifiability verdict (inf where structurally not)
    rel_halfwidth: np.ndarray = field(default_factory=lambda: np.zeros(0))
    #: why a parameter is not identifiable ("" where it is)
    reason: tuple[str, ...] = ()
    #: singular values of the column-normalised Jacobian, largest first
    singular_values: np.ndarray = field(default_factory=lambda: np.zeros(0))
    #: the (weighted) residual vector at the estimate
    residuals: np.ndarray = field(default_factory=lambda: np.zeros(0), repr=False)
    #: rule 4: actual / predicted rise of the sum of squares at the worse interval end (NaN: not checked)
    linearity: np.ndarray = field(default_factory=lambda: np.zeros(0))
    #: the central-difference Jacobian at the estimate in the search coordinates (``ln theta`` where
    #: ``log_scale``), residuals x parameters (model.identification.correlated builds its sandwich intervals from it)
    jacobian: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)), repr=False)
    #: per parameter: searched as ``ln theta`` (True) or linearly
    log_scale: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))

    def __getitem__(self, name: str) -> float:
        """The estimate of one parameter by name."""
        return float(self.estimate[self.names.index(name)])

    def table(self) -> pd.DataFrame:
        """One row per parameter: ``parameter, estimate, ci_low, ci_high, identifiable, std, rel_halfwidth,
        linearity, reason``."""
        n = len(self.names)
        return pd.DataFrame({
            "parameter": list(self.names),
            "estimate": np.asarray(self.estimate, float),
            "ci_low": np.asarray(self.ci_low, float),
            "ci_high": np.asarray(self.ci_high, float),
            "identifiable": np.asarray(self.identifiable, bool),
            "std": np.asarray(self.std, float),
            "rel_halfwidth": (np.asarray(self.rel_halfwidth, float) if len(self.rel_halfwidth) == n
                              else np.full(n, np.nan)),
            "linearity": np.asarray(self.linearity, float) if len(self.linearity) == n else np.full(n, np.nan),
            "reason": list(self.reason) if len(self.reason) == n else [""] * n,
        })
