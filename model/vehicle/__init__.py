"""The vehicle application: road load, the closed-loop vehicle, drive cycles and the linear model's validity.

Imports the core, the analyses and :mod:`model.control` (the driver's PI tuning rule); nothing
imports it but the studies.

- :mod:`.road`             the vehicle (road load, shaft mapping, motor rating; re-exported here)
- :mod:`.wheel_energy`     wheel power and energy over a speed trace, exact and FASTSim's (re-exported here)
- :mod:`.plant`            driver, smoothed road, the closed loop composed from the core's parts
- :mod:`.drive_cycle`      a vehicle on a speed trace, its metrics and energy balance
- :mod:`.linear_validity`  the nonlinear vehicle plant in the paper's topology and the linear model's validity
"""

from .road import UNITS, MotorRating, ShaftLoad, Vehicle, dc_motor, kmh
from .wheel_energy import wheel_energy_continuous, wheel_energy_fastsim, wheel_power, wheel_power_fastsim

__all__ = ["Vehicle", "ShaftLoad", "MotorRating", "dc_motor", "wheel_power", "wheel_power_fastsim",
           "wheel_energy_fastsim", "wheel_energy_continuous", "UNITS", "kmh"]
