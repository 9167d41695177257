"""Parameter identification (imports the core and the analyses only).

- :mod:`.identify`        least-squares fits with Jacobian intervals and the identifiability rule
- :mod:`.powertrain_fit`  the unified model as a residual function, multi-start fits
- :mod:`.cell`            n-RC Thevenin cells fitted to current/voltage records
- :mod:`.correlated`      intervals for correlated residuals (sandwich covariance, effective samples)
"""
