# Tuned by `fomav tune` (2026-12-20): scipy.optimize Nelder-Mead (adaptive),
# 168 of 168 flights of paper-nominal.yaml over 25.13 s (8 per searched coordinate),
# cost = ISE(x,y,z) + 1 ISE(phi,theta,psi) + 0.001 IADU_thrust + 0.01 IADU_torques
# (fomav/tuning.py): 0.83839 at the start, 0.10377 tuned.
# Started from a random point (seed 0, within 0.2 of the stored gains, the first of 2 draws that flies); searched this controller's tunable() box
# (log-scaled), y tied to x, theta to phi, PITCH to ROLL.
# The disturbed scenarios use these gains unchanged.
# Feng, Han, Yu 2014 full-order SMC (the paper's ref. 12; eqs. 9-13), per axis;
# docs/baselines.md. Same surfaces and hand-chosen start as foritsm.yaml (the
# optimiser, `fomav tune`, may rewrite this file). mu is μ2; μ1 = μ/(2-μ).
limits: {tilt_max: 0.6, thrust_min: 0.05, thrust_max: 0.9}
command_filter: {omega: 24.5131, zeta: 1.0}
axes:
  x: {kappa1: 1.76251, kappa2: 1.68728, mu: 0.612731, sig_eps: 0.05, T: 0.634801, Upsilon_d: 0.0665123,
    Upsilon_T: 0.3, zeta0: 0.1}
  y: {kappa1: 1.76251, kappa2: 1.68728, mu: 0.612731, sig_eps: 0.05, T: 0.634801, Upsilon_d: 0.0665123,
    Upsilon_T: 0.3, zeta0: 0.1}
  z: {kappa1: 58.161, kappa2: 30.6231, mu: 0.79589, sig_eps: 0.05, T: 0.0183758, Upsilon_d: 0.333236,
    Upsilon_T: 0.5, zeta0: 0.2}
  phi: {kappa1: 2.86696, kappa2: 8.82318, mu: 0.699694, sig_eps: 0.05, T: 4.4759, Upsilon_d: 0.811111,
    Upsilon_T: 2.4, zeta0: 0.5}
  theta: {kappa1: 2.86696, kappa2: 8.82318, mu: 0.699694, sig_eps: 0.05, T: 4.4759, Upsilon_d: 0.811111,
    Upsilon_T: 2.4, zeta0: 0.5}
  psi: {kappa1: 6.07361, kappa2: 19.4041, mu: 0.519575, sig_eps: 0.05, T: 0.085237, Upsilon_d: 0.351308,
    Upsilon_T: 2.4, zeta0: 0.5}
