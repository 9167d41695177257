"""Analyses of systems built in :mod:`model.core` (imports only the core).

- :mod:`.modes`      poles, damping, time constants, participation factors and physical labels;
                     batched sweeps (eigenvalue kernels in :mod:`.eig`)
- :mod:`.frequency`  frequency response, DC gain and bandwidth that survive the SOC integrator
- :mod:`.margins`    gain, phase, delay and vector margins of a loop
- :mod:`.energy`     power, energy and the energy balance of any system that declares its physics
- :mod:`.transient`  step metrics (rise, overshoot, sag) with exact references
- :mod:`.ensemble`   batched analyses over many parameter sets (the Monte Carlo study)
"""
