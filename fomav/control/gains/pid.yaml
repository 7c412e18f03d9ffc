# Cascaded PID like PX4's multicopter controllers (docs/baselines.md).
# PX4 parameter names, SI units (m, m/s, rad, rad/s); rate-loop gains are
# angular acceleration per rate error (torque = J x output), not PX4's
# normalised torque. Hand-chosen start near PX4's defaults; `fomav tune` may
# rewrite this file.
limits:
  tilt_max: 0.6
  thrust_min: 0.05
  thrust_max: 0.9
MPC_XY_P: 0.95
MPC_Z_P: 1.0
MPC_XY_VEL_P_ACC: 1.8
MPC_XY_VEL_I_ACC: 0.4
MPC_XY_VEL_D_ACC: 0.2
MPC_Z_VEL_P_ACC: 4.0
MPC_Z_VEL_I_ACC: 2.0
MPC_Z_VEL_D_ACC: 0.0
MPC_XY_VEL_MAX: 12.0
MPC_Z_VEL_MAX_UP: 3.0
MPC_Z_VEL_MAX_DN: 1.5
MPC_XY_VEL_I_LIM: 3.0       # m/s^2 (not a PX4 parameter: PX4 limits by anti-reset windup only)
MPC_Z_VEL_I_LIM: 5.0        # m/s^2
MC_ROLL_P: 6.5
MC_PITCH_P: 6.5
MC_YAW_P: 2.8
MC_ROLLRATE_P: 25.0
MC_ROLLRATE_I: 10.0
MC_ROLLRATE_D: 0.02
MC_ROLLRATE_FF: 0.0
MC_PITCHRATE_P: 25.0
MC_PITCHRATE_I: 10.0
MC_PITCHRATE_D: 0.02
MC_PITCHRATE_FF: 0.0
MC_YAWRATE_P: 10.0
MC_YAWRATE_I: 5.0
MC_YAWRATE_D: 0.0
MC_YAWRATE_FF: 0.0
MC_RR_INT_LIM: 30.0         # rad/s^2
MC_PR_INT_LIM: 30.0
MC_YR_INT_LIM: 30.0
MC_ROLLRATE_MAX: 3.84       # rad/s (PX4 default 220 deg/s)
MC_PITCHRATE_MAX: 3.84
MC_YAWRATE_MAX: 3.49        # rad/s (200 deg/s)
