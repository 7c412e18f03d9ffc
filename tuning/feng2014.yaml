# Tuned by `fomav tune` (2026-12-20): scipy.optimize Nelder-Mead (adaptive),
# 168 of 168 flights of paper-nominal.yaml over 25.13 s (8 per searched coordinate),
# cost = ISE(x,y,z) + 1 ISE(phi,theta,psi) + 0.001 IADU_thrust + 0.01 IADU_torques
# (fomav/tuning.py): 0.097281 at the start, 0.082533 tuned.
# Started from the stored gains; searched this controller's tunable() box
# (log-scaled), y tied to x, theta to phi, PITCH to ROLL.
# Best of 3 starts (r0 the stored gains, the others random points of the box that fly):
# final costs r0 0.082533, r1 0.10377, r2 0.1358; r0 kept.
# The disturbed scenarios use these gains unchanged.
# Feng, Han, Yu 2014 full-order SMC (the paper's ref. 12; eqs. 9-13), per axis;
# docs/baselines.md. Same surfaces and hand-chosen start as foritsm.yaml (the
# optimiser, `fomav tune`, may rewrite this file). mu is μ2; μ1 = μ/(2-μ).
limits: {tilt_max: 0.6, thrust_min: 0.05, thrust_max: 0.9}
command_filter: {omega: 14.2247, zeta: 1.0}
axes:
  x: {kappa1: 2.10766, kappa2: 1.89016, mu: 0.687794, sig_eps: 0.05, T: 0.173106, Upsilon_d: 0.0457562,
    Upsilon_T: 0.3, zeta0: 0.1}
  y: {kappa1: 2.10766, kappa2: 1.89016, mu: 0.687794, sig_eps: 0.05, T: 0.173106, Upsilon_d: 0.0457562,
    Upsilon_T: 0.3, zeta0: 0.1}
  z: {kappa1: 6.6763, kappa2: 4.31909, mu: 0.643845, sig_eps: 0.05, T: 0.288806, Upsilon_d: 0.201715,
    Upsilon_T: 0.5, zeta0: 0.2}
  phi: {kappa1: 38.2284, kappa2: 6.44738, mu: 0.661153, sig_eps: 0.05, T: 0.980893, Upsilon_d: 1.49773,
    Upsilon_T: 2.4, zeta0: 0.5}
  theta: {kappa1: 38.2284, kappa2: 6.44738, mu: 0.661153, sig_eps: 0.05, T: 0.980893, Upsilon_d: 1.49773,
    Upsilon_T: 2.4, zeta0: 0.5}
  psi: {kappa1: 48.3574, kappa2: 8.21155, mu: 0.670841, sig_eps: 0.05, T: 0.415345, Upsilon_d: 1.1927,
    Upsilon_T: 2.4, zeta0: 0.5}
