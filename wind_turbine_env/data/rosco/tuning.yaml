# ROSCO tuning inputs for the WindPACT 1.5 MW turbine of this package (read by tools/tune_rosco.py).
# The turbine's own figures (rotor and generator inertia, gear ratio, radius, rated speed and power,
# generator efficiency, pitch limits and rate, flap frequency) are NOT repeated here: the script takes
# them from wind_turbine_env/data/windpact-1.5mw/turbine.toml via load_turbine() and the rotor
# performance table from tools/rosco_performance.py. v_rated is computed from the table.
turbine_params:
  v_min: 3.0                  # [m/s] cut-in (WindPACT 1.5 MW: 3 m/s)
  v_max: 25.0                 # [m/s] cut-out
  max_torque_rate: 8376.58    # [N m/s] HSS: rated torque per second (VS_MaxRat; no public figure)
  bld_edgewise_freq: 16.0     # [rad/s] sets the generator-speed low-pass corner, F_LPFCornerFreq = 1/4 of it
                              # (4 rad/s: above the 0.2 rad/s PI bandwidth, below 3P = 6.4 rad/s); the
                              # simulator has no edgewise mode
  TSR_operational: 0          # 0: the Cp-maximising TSR of the table

controller_params:
  LoggingLevel: 0             # no .dbg files
  F_LPFType: 1                # first-order low-pass on generator speed
  F_NotchType: 0
  IPC_ControlMode: 0          # DISCON_IPC.IN: 1 (1P), gains from tools/tune_rosco.py's IPC sweep
  VS_ControlMode: 2           # TSR tracking with the wind-speed estimate below rated
  VS_ConstPower: 0            # constant (rated) torque above rated, as the FAST baseline
  PC_ControlMode: 1           # gain-scheduled PI collective pitch
  Y_ControlMode: 0
  SS_Mode: 1                  # set-point smoother between torque and pitch loops
  WE_Mode: 2                  # extended Kalman filter wind-speed estimator (needs Cp_Ct_Cq.txt)
  PS_Mode: 0                  # no peak shaving / minimum-pitch schedule: fine pitch 2.6 deg below rated
  SD_Mode: 0
  Fl_Mode: 0
  TD_Mode: 0
  Flp_Mode: 0
  zeta_pc: [0.7]              # pitch loop damping ratio (sweep 0.2/1.0 ... 0.5/0.7 on a 14 -> 16 m/s step:
                              # 0.3/0.7 cuts the overspeed from 22.34 to 22.02 rpm with a calm pitch rate)
  omega_pc: [0.3]             # [rad/s] pitch loop natural frequency
  zeta_vs: 0.85               # torque loop damping ratio
  omega_vs: 0.2               # [rad/s] torque loop natural frequency
  max_torque_factor: 1.2      # VS_MaxTq = 1.2 x rated = generator_torque_max of turbine.toml
  IPC_Ki1p: 0.0               # IPC variant: overwritten by the sweep result
  IPC_Kp1p: 0.0
  DISCON:
    Echo: 0
    F_LPFCornerFreq: 4.0      # [rad/s] explicit (= bld_edgewise_freq / 4)

# 1P IPC variant (DISCON_IPC.IN): integral gain chosen by tools/tune_rosco.py on the tuning scenario
# (steady 15 m/s, shear exponent 0.194, tower shadow on, no wake, no turbulence: NOT the acceptance
# field with the sweeping wake). In steady shear any integral gain removes the 1P flap moment in the
# end, so the criterion is the loop bandwidth: the IPC d-q integral loop acts as a first-order lag whose
# rate is measured from the decay of the 1P flap amplitude after the controller starts (t = 2-8 s vs
# 8-14 s); the largest candidate whose rate is <= bandwidth_fraction_1p x rated rotor speed (the usual
# "well below 1P" rule for Coleman-transform IPC, which assumes the d-q loads are quasi-static), whose
# mean |pitch rate| is <= ipc_pitch_rate_limit and that keeps rated speed within 1 % is taken.
ipc_tuning:
  wind_speed: 15.0
  shear_exponent: 0.194
  duration: 60.0              # [s] simulated per candidate; the last 30 s are scored
  candidates: [0.0, 2.5e-9, 5.0e-9, 1.0e-8, 2.0e-8, 4.0e-8, 8.0e-8]   # IPC_KI(1) [rad/(N m s)]
  ipc_pitch_rate_limit: 0.035 # [rad/s] (2 deg/s) mean |pitch rate| bound
  bandwidth_fraction_1p: 0.1  # IPC loop rate <= 0.1 x 2.14 rad/s
  IPC_Vramp: [10.0, 12.0]     # [m/s] IPC faded in between these estimated wind speeds
  IPC_IntSat: 0.1             # [rad] integrator saturation (ROSCO writes it with one decimal)
