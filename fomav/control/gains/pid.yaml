# Tuned by `fomav tune` (2026-12-14): scipy.optimize Nelder-Mead (adaptive),
# 160 of 160 flights of paper-nominal.yaml over 25.13 s,
# cost = ISE(x,y,z) + 1 ISE(phi,theta,psi) + 0.001 IADU_thrust + 0.01 IADU_torques
# (fomav/tuning.py): 0.10683 at the start, 0.03939 tuned.
# Searched: this controller's tunable() box; y tied to x, theta to phi, PITCH to ROLL.
# The disturbed scenarios use these gains unchanged.
# Cascaded PID like PX4's multicopter controllers (docs/baselines.md).
# PX4 parameter names, SI units (m, m/s, rad, rad/s); rate-loop gains are
# angular acceleration per rate error (torque = J x output), not PX4's
# normalised torque. Hand-chosen start near PX4's defaults; `fomav tune` may
# rewrite this file.
limits: {tilt_max: 0.6, thrust_min: 0.05, thrust_max: 0.9}
MPC_XY_P: 2.33252
MPC_Z_P: 3.57494
MPC_XY_VEL_P_ACC: 3.92924
MPC_XY_VEL_I_ACC: 0.384304
MPC_XY_VEL_D_ACC: 0.0556115
MPC_Z_VEL_P_ACC: 7.4979
MPC_Z_VEL_I_ACC: 0.595418
MPC_Z_VEL_D_ACC: 0.0
MPC_XY_VEL_MAX: 12.0
MPC_Z_VEL_MAX_UP: 3.0
MPC_Z_VEL_MAX_DN: 1.5
MPC_XY_VEL_I_LIM: 3.0
MPC_Z_VEL_I_LIM: 5.0
MC_ROLL_P: 13.2146
MC_PITCH_P: 13.2146
MC_YAW_P: 2.92072
MC_ROLLRATE_P: 21.2108
MC_ROLLRATE_I: 6.36378
MC_ROLLRATE_D: 0.0175861
MC_ROLLRATE_FF: 0.0
MC_PITCHRATE_P: 21.2108
MC_PITCHRATE_I: 6.36378
MC_PITCHRATE_D: 0.0175861
MC_PITCHRATE_FF: 0.0
MC_YAWRATE_P: 13.0036
MC_YAWRATE_I: 4.66682
MC_YAWRATE_D: 0.0
MC_YAWRATE_FF: 0.0
MC_RR_INT_LIM: 30.0
MC_PR_INT_LIM: 30.0
MC_YR_INT_LIM: 30.0
MC_ROLLRATE_MAX: 3.84
MC_PITCHRATE_MAX: 3.84
MC_YAWRATE_MAX: 3.49
