"""The paper's core: parameters, subsystems, composition and simulation (the lowest layer of :mod:`model`).

- :mod:`.parameters`  the parameter set, its units and validation (``Parameters.from_mapping``)
- :mod:`.physics`     power flows and stored energies, declared in signal names
- :mod:`.system`      the project's system type (a python-control system + signal names + physics)
- :mod:`.subsystems`  each subsystem's equations, once: battery (n RC pairs), drivetrain, source,
                      nonlinear battery, vehicle drivetrain, inverter
- :mod:`.compose`     joining subsystems by signal name (linear: ``interconnect``; nonlinear: the
                      wiring resolved once into index arrays)
- :mod:`.statespace`  the paper's models as compositions: ``unified``, ``drivetrain_only``, ``battery_only``
- :mod:`.simulate`    one simulation API (exact for LTI, stiff integrator for nonlinear); its exact
                      ZOH kernels in :mod:`.zoh`, its carried Radau in :mod:`.radau` and :mod:`.stretches`
- :mod:`.equilibria`  linearisation (complex step) and the one equilibrium solver
- :mod:`.interconnect` the batched composition of linear parts (thousands of parameter sets at once)
- :mod:`.ocv`         open-circuit-voltage curves Voc(SOC)

Imports nothing from the layers above (``tests/test_layout.py``).
"""
