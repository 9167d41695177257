# The paper's published numbers: the only values typed in from the paper, used as expected values
# by the results check (python -m studies.check) and quoted next to the reproduced values in the
# report.  Tolerances match the digits the paper prints: half a unit in the last printed digit.
poles:
  source: "Fig. 12 (MATLAB eig(A), printed to 4 decimals)"
  unified:
    model: unified
    values: [0.0, -81.8535, -8.1532, -0.0050]
    tolerance: 0.00005
  drivetrain_only:
    model: drivetrain_only
    real: [-25.0033, -25.0033]
    imag: [6.4679, -6.4679]
    tolerance: 0.00005
parameters:
  source: "Section 5.3, Fig. 2"
  battery: {Voc: 400.0, Rs: 0.04, Rth: 0.02, Cth: 10000.0, Qnom_Ah: 100.0}
  drivetrain: {Ra: 0.05, La: 0.001, Kt: 1.0, Kv: 1.0, Jeq: 1.5, Beq: 0.01}
  initial_state: {Vc: 400.0, ia: 0.0, wm: 0.0, SOC: 1.0}
pole_migration_Cth_F:
  source: "Fig. 6 (Cth_vec)"
  values: [2000.0, 5000.0, 10000.0, 20000.0, 50000.0]
step_load:
  source: "Section 6.2"
  T_load_step_Nm: 50.0
statements:
  # qualitative statements quoted in the report next to the reproduced values
  stability: "stable with one marginal (integrator) mode due to SOC (Sec. 6.3)"
  underdamped: "a lightly underdamped response before settling (Sec. 6.2); a minor underdamped oscillation consistent with the complex conjugate pair of system poles (Sec. 8.1)"
  vc_drop: "the battery capacitor voltage shows an immediate drop (Sec. 6.2)"
  cth_migration: "increasing Cth shifts the electrochemical pole closer to the imaginary axis (Sec. 6.4.3)"
  impedance_damping: "the electromechanical pole pair becomes less damped as battery impedance increases (Sec. 6.4.3)"
  regen: "the transient response during regenerative braking differs noticeably from motoring (Sec. 6.4.4)"
  bandwidth: "bandwidth defines how quickly the system can respond to changes in control inputs (Sec. 6.3); no value is printed"
