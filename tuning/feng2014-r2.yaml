# Tuned by `fomav tune` (2026-12-20): scipy.optimize Nelder-Mead (adaptive),
# 168 of 168 flights of paper-nominal.yaml over 25.13 s (8 per searched coordinate),
# cost = ISE(x,y,z) + 1 ISE(phi,theta,psi) + 0.001 IADU_thrust + 0.01 IADU_torques
# (fomav/tuning.py): 0.62719 at the start, 0.1358 tuned.
# Started from a random point (seed 0, within 0.2 of the stored gains, the first of 1 draws that flies); searched this controller's tunable() box
# (log-scaled), y tied to x, theta to phi, PITCH to ROLL.
# The disturbed scenarios use these gains unchanged.
# Feng, Han, Yu 2014 full-order SMC (the paper's ref. 12; eqs. 9-13), per axis;
# docs/baselines.md. Same surfaces and hand-chosen start as foritsm.yaml (the
# optimiser, `fomav tune`, may rewrite this file). mu is μ2; μ1 = μ/(2-μ).
limits: {tilt_max: 0.6, thrust_min: 0.05, thrust_max: 0.9}
command_filter: {omega: 22.1332, zeta: 1.0}
axes:
  x: {kappa1: 0.951414, kappa2: 1.14004, mu: 0.665496, sig_eps: 0.05, T: 0.0620901, Upsilon_d: 0.0330704,
    Upsilon_T: 0.3, zeta0: 0.1}
  y: {kappa1: 0.951414, kappa2: 1.14004, mu: 0.665496, sig_eps: 0.05, T: 0.0620901, Upsilon_d: 0.0330704,
    Upsilon_T: 0.3, zeta0: 0.1}
  z: {kappa1: 14.7923, kappa2: 10.0495, mu: 0.569923, sig_eps: 0.05, T: 0.11032, Upsilon_d: 1.41113,
    Upsilon_T: 0.5, zeta0: 0.2}
  phi: {kappa1: 6.21105, kappa2: 20.0879, mu: 0.480943, sig_eps: 0.05, T: 0.271431, Upsilon_d: 0.403583,
    Upsilon_T: 2.4, zeta0: 0.5}
  theta: {kappa1: 6.21105, kappa2: 20.0879, mu: 0.480943, sig_eps: 0.05, T: 0.271431, Upsilon_d: 0.403583,
    Upsilon_T: 2.4, zeta0: 0.5}
  psi: {kappa1: 15.8819, kappa2: 29.9639, mu: 0.573379, sig_eps: 0.05, T: 0.676778, Upsilon_d: 3.27824,
    Upsilon_T: 2.4, zeta0: 0.5}
