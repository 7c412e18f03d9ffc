# Tuned by `fomav tune` (2026-12-14): scipy.optimize Nelder-Mead (adaptive),
# 160 of 160 flights of paper-nominal.yaml over 25.13 s,
# Pass 2 of 2; pass 1 (same method and budget) started from the hand-chosen gains: 0.31409 -> 0.14664.
# cost = ISE(x,y,z) + 1 ISE(phi,theta,psi) + 0.001 IADU_thrust + 0.01 IADU_torques
# (fomav/tuning.py): 0.14664 at the start, 0.097281 tuned.
# Started from the stored gains; searched this controller's tunable() box
# (log-scaled), y tied to x, theta to phi, PITCH to ROLL.
# The disturbed scenarios use these gains unchanged.
# Feng, Han, Yu 2014 full-order SMC (the paper's ref. 12; eqs. 9-13), per axis;
# docs/baselines.md. Same surfaces and hand-chosen start as foritsm.yaml (the
# optimiser, `fomav tune`, may rewrite this file). mu is μ2; μ1 = μ/(2-μ).
limits: {tilt_max: 0.6, thrust_min: 0.05, thrust_max: 0.9}
command_filter: {omega: 17.9879, zeta: 1.0}
axes:
  x: {kappa1: 1.99829, kappa2: 1.89686, mu: 0.614454, sig_eps: 0.05, T: 0.269512, Upsilon_d: 0.0682245,
    Upsilon_T: 0.3, zeta0: 0.1}
  y: {kappa1: 1.99829, kappa2: 1.89686, mu: 0.614454, sig_eps: 0.05, T: 0.269512, Upsilon_d: 0.0682245,
    Upsilon_T: 0.3, zeta0: 0.1}
  z: {kappa1: 5.92619, kappa2: 2.88485, mu: 0.61375, sig_eps: 0.05, T: 0.214828, Upsilon_d: 0.408349,
    Upsilon_T: 0.5, zeta0: 0.2}
  phi: {kappa1: 28.1679, kappa2: 7.79895, mu: 0.613669, sig_eps: 0.05, T: 0.783856, Upsilon_d: 3.58507,
    Upsilon_T: 2.4, zeta0: 0.5}
  theta: {kappa1: 28.1679, kappa2: 7.79895, mu: 0.613669, sig_eps: 0.05, T: 0.783856, Upsilon_d: 3.58507,
    Upsilon_T: 2.4, zeta0: 0.5}
  psi: {kappa1: 58.1548, kappa2: 6.66391, mu: 0.634443, sig_eps: 0.05, T: 0.281755, Upsilon_d: 2.69421,
    Upsilon_T: 2.4, zeta0: 0.5}
