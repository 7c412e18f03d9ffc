# Tuned by `fomav tune` (2026-12-14): scipy.optimize Nelder-Mead (adaptive),
# 160 of 160 flights of paper-nominal.yaml over 25.13 s,
# cost = ISE(x,y,z) + 1 ISE(phi,theta,psi) + 0.001 IADU_thrust + 0.01 IADU_torques
# (fomav/tuning.py): 0.31409 at the start, 0.14664 tuned.
# Searched: this controller's tunable() box; y tied to x, theta to phi, PITCH to ROLL.
# The disturbed scenarios use these gains unchanged.
# Feng, Han, Yu 2014 full-order SMC (the paper's ref. 12; eqs. 9-13), per axis;
# docs/baselines.md. Same surfaces and hand-chosen start as foritsm.yaml (the
# optimiser, `fomav tune`, may rewrite this file). mu is μ2; μ1 = μ/(2-μ).
limits: {tilt_max: 0.6, thrust_min: 0.05, thrust_max: 0.9}
command_filter: {omega: 30.0, zeta: 1.0}
axes:
  x: {kappa1: 2.14754, kappa2: 1.57957, mu: 0.573743, sig_eps: 0.05, T: 0.23608, Upsilon_d: 0.0953309,
    Upsilon_T: 0.3, zeta0: 0.1}
  y: {kappa1: 2.14754, kappa2: 1.57957, mu: 0.573743, sig_eps: 0.05, T: 0.23608, Upsilon_d: 0.0953309,
    Upsilon_T: 0.3, zeta0: 0.1}
  z: {kappa1: 5.62892, kappa2: 2.57509, mu: 0.585876, sig_eps: 0.05, T: 0.221102, Upsilon_d: 0.777119,
    Upsilon_T: 0.5, zeta0: 0.2}
  phi: {kappa1: 24.7867, kappa2: 6.91457, mu: 0.581614, sig_eps: 0.05, T: 0.493369, Upsilon_d: 6.85957,
    Upsilon_T: 2.4, zeta0: 0.5}
  theta: {kappa1: 24.7867, kappa2: 6.91457, mu: 0.581614, sig_eps: 0.05, T: 0.493369, Upsilon_d: 6.85957,
    Upsilon_T: 2.4, zeta0: 0.5}
  psi: {kappa1: 26.612, kappa2: 7.10672, mu: 0.593778, sig_eps: 0.05, T: 0.220041, Upsilon_d: 5.43019,
    Upsilon_T: 2.4, zeta0: 0.5}
