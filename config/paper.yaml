# The paper's Section 5.3 parameter set (SI units) and the study settings.
# Copy this file, change values, and run:
#   snakemake --cores 2 --configfile my_pack.yaml --config results=results/my_pack
results: results

battery:
  Voc: 400.0       # V     open-circuit voltage (~400 V, 40 kWh pack)
  Rs: 0.04         # Ohm   series internal resistance
  Rth: 0.02        # Ohm   Thevenin resistance
  Cth: 10000.0     # F     Thevenin capacitance
  Qnom_Ah: 100.0   # Ah    nominal capacity (Qnom = 3600 * Qnom_Ah C)

drivetrain:
  Ra: 0.05         # Ohm        armature resistance
  La: 0.001        # H          armature inductance
  Kt: 1.0          # N m/A      torque constant
  Kv: 1.0          # V s/rad    back-EMF constant (Kv = Kt in SI)
  Jeq: 1.5         # kg m^2     equivalent inertia of motor + vehicle at the shaft
  Beq: 0.01        # N m s/rad  equivalent viscous friction

initial_state:     # paper convention: Vc is the capacitor voltage, Vc0 = Voc is a rested battery
  Vc: 400.0        # V
  ia: 0.0          # A
  wm: 0.0          # rad/s
  SOC: 1.0         # -
