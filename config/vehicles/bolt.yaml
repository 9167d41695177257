# 2020 Chevrolet Bolt EV: road load and drive from FASTSim 3.1.0's own vehicle file, plus public data.
# Written by tools/import_fastsim.py (do not edit by hand: rerun it). SI units (model/vehicle/road.py).
# The pipeline reads this file; it never needs FASTSim.
name: 2020 Chevrolet Bolt EV

vehicle:                         # a config `vehicle:` section (model.vehicle.Vehicle.from_mapping)
  mass:                    1626.129               # kg
  wheel_radius:            0.3234                 # m
  num_wheels:              4                      # 1
  wheel_inertia:           0.815                  # kg m^2
  gear_ratio:              7.05                   # 1  public data, not in FASTSim (source.public)
  transmission_efficiency: 0.98                   # 1
  motor_inertia:           0.05                   # kg m^2  estimate (source.public)
  drag_coef:               0.309                  # 1
  frontal_area:            2.396898               # m^2
  rr_coef:                 0.007767205248456686   # 1
  air_density:             1.1728476932776806     # kg/m^3  FASTSim's own (fastsim.Air.get_density(): 22 C, 180 m), not the 1.2 its history shows
  gravity:                 9.8                    # m/s^2  FASTSim's constant
  grade:                   0.0                    # 1  level road (UDDS and HWFET are level)

# At 50 km/h (model.vehicle.Vehicle.shaft): wm0 = 302.8 rad/s, Jeq = 3.537 kg m^2, Beq = 0.02591 N m s/rad,
# T_load = 9.716 N m (T_0 = 1.872 N m); the paper: Jeq = 1.5, Beq = 0.01.

pack:                            # FASTSim's battery (source.paths), nominal voltage from public data
  energy_capacity:         237600000.0            # J
  P_out_max:               165000.0               # W
  min_soc:                 0.0                    # 1
  max_soc:                 1.0                    # 1
  P_aux:                   250.0                  # W
  V_nominal:               350.0                  # V

# DC-equivalent motor (model.vehicle.dc_motor(vehicle, rating); docs/vehicle.md): Kt = Kv puts the no-load
# speed at V_nominal at the published top speed, Ra books the motor's whole loss at P_max as copper loss at
# peak torque, La = tau_a Ra. A proposal for the linear model, not a measured machine.
# No-load speed margin over the cycles' peaks: UDDS peak 91.3 km/h: x1.60, HWFET peak 96.4 km/h: x1.52.
motor:
  rating:
    V_nominal:             350.0                  # V  GM: 96 cell groups in series (288 cells, 96s3p) at ~3.65 V per NMC cell
    v_top:                 40.68064               # m/s  published top speed 91 mph (146 km/h)
    P_max:                 149139.974             # W  pt_type.BEV.em.pwr_out_max_watts: FASTSim's value; GM publishes 150 kW
    T_max:                 360.0                  # N m  GM: 360 N m (266 lb ft) peak motor torque
    efficiency_at_P_max:   0.9668753265851735     # 1  FASTSim pt_type.BEV.em.eff_interp_achieved.data.values.data[-1] (at fraction 1.0 of P_max)
    tau_a:                 0.02                   # s  the paper's La/Ra = 0.001/0.05 s, carried over
  Kt:                      0.3946673196128717     # N m/A
  Kv:                      0.3946673196128717     # V s/rad
  Ra:                      0.006140907013158193   # Ohm
  La:                      0.00012281814026316387 # H
  I_max:                   912.1606530612243      # A  motor current at T_max (not the battery current)
  wm_no_load:              886.822857142857       # rad/s  at V_nominal
  wm_base:                 414.27770555555554     # rad/s  P_max / T_max

source:
  fastsim_version: 3.1.0
  resource: "2020 Chevrolet Bolt EV thrml.yaml"   # fastsim.Vehicle.from_resource(...)
  paths:                         # key in this file: where its value comes from
    vehicle.mass: "Vehicle.to_dict() mass_kilograms"
    vehicle.wheel_radius: "Vehicle.to_dict() chassis.wheel_radius_meters"
    vehicle.num_wheels: "Vehicle.to_dict() chassis.num_wheels"
    vehicle.wheel_inertia: "Vehicle.to_dict() chassis.wheel_inertia_kilogram_square_meters"
    vehicle.transmission_efficiency: "Vehicle.to_dict() pt_type.BEV.transmission.eff_interp"
    vehicle.drag_coef: "Vehicle.to_dict() chassis.drag_coef"
    vehicle.frontal_area: "Vehicle.to_dict() chassis.frontal_area_square_meters"
    vehicle.rr_coef: "Vehicle.to_dict() chassis.wheel_rr_coef"
    vehicle.air_density: "fastsim.Air.get_density() (default 22 C, 180 m); equals the density in the drag history (checked)"
    vehicle.gravity: "FASTSim's constant 9.8 (checked on the rolling-resistance history)"
    pack.energy_capacity: "Vehicle.to_dict() pt_type.BEV.res.energy_capacity_joules"
    pack.P_out_max: "Vehicle.to_dict() pt_type.BEV.res.pwr_out_max_watts"
    pack.min_soc: "Vehicle.to_dict() pt_type.BEV.res.min_soc"
    pack.max_soc: "Vehicle.to_dict() pt_type.BEV.res.max_soc"
    pack.P_aux: "Vehicle.to_dict() pwr_aux_base_watts"
    motor.rating.P_max: "Vehicle.to_dict() pt_type.BEV.em.pwr_out_max_watts"
    motor.rating.efficiency_at_P_max: "Vehicle.to_dict() pt_type.BEV.em.eff_interp_achieved.data.values.data[-1]"
  public:                        # values FASTSim's file does not have
    vehicle.gear_ratio: "final drive ratio 7.05:1 (GM's Bolt EV powertrain release, 2016; the same drive unit through 2021)"
    vehicle.motor_inertia: "estimate, not published: a solid steel rotor of ~0.15 m diameter and ~0.12 m length, 0.5 m r^2 = 0.05 kg m^2; it is 1.4 % of Jeq"
    motor.rating.V_nominal: "GM: 96 cell groups in series (288 cells, 96s3p) at ~3.65 V per NMC cell"
    motor.rating.v_top: "published top speed 91 mph (146 km/h)"
    motor.rating.T_max: "GM: 360 N m (266 lb ft) peak motor torque"
