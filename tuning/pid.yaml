# Tuned by `fomav tune` (2026-12-20): scipy.optimize Nelder-Mead (adaptive),
# 112 of 112 flights of paper-nominal.yaml over 25.13 s (8 per searched coordinate),
# cost = ISE(x,y,z) + 1 ISE(phi,theta,psi) + 0.001 IADU_thrust + 0.01 IADU_torques
# (fomav/tuning.py): 0.038904 at the start, 0.038869 tuned.
# Started from the stored gains; searched this controller's tunable() box
# (log-scaled), y tied to x, theta to phi, PITCH to ROLL.
# Best of 3 starts (r0 the stored gains, the others random points of the box that fly):
# final costs r0 0.038869, r1 0.042535, r2 1.2144; r0 kept.
# The disturbed scenarios use these gains unchanged.
# Cascaded PID like PX4's multicopter controllers (docs/baselines.md).
# PX4 parameter names, SI units (m, m/s, rad, rad/s); rate-loop gains are
# angular acceleration per rate error (torque = J x output), not PX4's
# normalised torque. Hand-chosen start near PX4's defaults; `fomav tune` may
# rewrite this file.
limits: {tilt_max: 0.6, thrust_min: 0.05, thrust_max: 0.9}
MPC_XY_P: 2.32361
MPC_Z_P: 3.87853
MPC_XY_VEL_P_ACC: 4.00963
MPC_XY_VEL_I_ACC: 0.397074
MPC_XY_VEL_D_ACC: 0.0118214
MPC_Z_VEL_P_ACC: 7.45724
MPC_Z_VEL_I_ACC: 1.13598
MPC_Z_VEL_D_ACC: 0.0
MPC_XY_VEL_MAX: 12.0
MPC_Z_VEL_MAX_UP: 3.0
MPC_Z_VEL_MAX_DN: 1.5
MPC_XY_VEL_I_LIM: 3.0
MPC_Z_VEL_I_LIM: 5.0
MC_ROLL_P: 15.9466
MC_PITCH_P: 15.9466
MC_YAW_P: 5.52131
MC_ROLLRATE_P: 20.3153
MC_ROLLRATE_I: 9.87831
MC_ROLLRATE_D: 0.0180015
MC_ROLLRATE_FF: 0.0
MC_PITCHRATE_P: 20.3153
MC_PITCHRATE_I: 9.87831
MC_PITCHRATE_D: 0.0180015
MC_PITCHRATE_FF: 0.0
MC_YAWRATE_P: 10.2978
MC_YAWRATE_I: 12.1696
MC_YAWRATE_D: 0.0
MC_YAWRATE_FF: 0.0
MC_RR_INT_LIM: 30.0
MC_PR_INT_LIM: 30.0
MC_YR_INT_LIM: 30.0
MC_ROLLRATE_MAX: 3.84
MC_PITCHRATE_MAX: 3.84
MC_YAWRATE_MAX: 3.49
