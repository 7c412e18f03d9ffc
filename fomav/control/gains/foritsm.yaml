# Tuned by `fomav tune` (2026-12-14): scipy.optimize Nelder-Mead (adaptive),
# 160 of 160 flights of paper-nominal.yaml over 25.13 s,
# cost = ISE(x,y,z) + 1 ISE(phi,theta,psi) + 0.001 IADU_thrust + 0.01 IADU_torques
# (fomav/tuning.py): 0.33155 at the start, 0.22507 tuned.
# Searched: this controller's tunable() box; y tied to x, theta to phi, PITCH to ROLL.
# The disturbed scenarios use these gains unchanged.
# FORITSM gains (Labbadi et al. 2023, eqs. 57-84), per axis; docs/foritsm.md.
# Hand-chosen stable start (the optimiser, `fomav tune`, may rewrite this file).
# The paper's §5.1 values (NOTES 5: κ1 = 192, κ2 = 72, μ = 9/16, α = 0.2,
# Λ = 0.05, ζ0 = 0.5, Υ_d = 14, Υ_T = 2.4) make the cascade diverge on this
# vehicle (motor lag, 500 Hz sampling); the position loop here is ~5x slower
# than the attitude loop. mu is μ2 (on ė); μ1 = μ/(2-μ) follows Lemma 1.
limits: {tilt_max: 0.6, thrust_min: 0.05, thrust_max: 0.9}
command_filter: {omega: 30.0, zeta: 1.0}
axes:
  x: {kappa1: 0.986819, kappa2: 1.01097, mu: 0.563779, sig_eps: 0.05, alpha: 0.211071, beta: 0.5,
    Lambda: 0.0516991, lam: 0.906161, T: 0.209692, Upsilon_d: 0.452479, Upsilon_T: 0.3, zeta0: 0.1,
    K_f: 1.79007}
  y: {kappa1: 0.986819, kappa2: 1.01097, mu: 0.563779, sig_eps: 0.05, alpha: 0.211071, beta: 0.5,
    Lambda: 0.0516991, lam: 0.906161, T: 0.209692, Upsilon_d: 0.452479, Upsilon_T: 0.3, zeta0: 0.1,
    K_f: 1.79007}
  z: {kappa1: 2.86778, kappa2: 2.10811, mu: 0.564646, sig_eps: 0.05, alpha: 0.201873, beta: 0.5, Lambda: 0.0515686,
    lam: 0.909721, T: 0.210501, Upsilon_d: 1.64776, Upsilon_T: 0.5, zeta0: 0.2, K_f: 5.13741}
  phi: {kappa1: 25.6309, kappa2: 8.36779, mu: 0.571567, sig_eps: 0.05, alpha: 0.207864, beta: 0.5,
    Lambda: 0.0594016, lam: 0.912572, T: 0.246486, Upsilon_d: 11.2021, Upsilon_T: 2.4, zeta0: 0.5,
    K_f: 4.71745}
  theta: {kappa1: 25.6309, kappa2: 8.36779, mu: 0.571567, sig_eps: 0.05, alpha: 0.207864, beta: 0.5,
    Lambda: 0.0594016, lam: 0.912572, T: 0.246486, Upsilon_d: 11.2021, Upsilon_T: 2.4, zeta0: 0.5,
    K_f: 4.71745}
  psi: {kappa1: 23.4229, kappa2: 5.70686, mu: 0.574886, sig_eps: 0.05, alpha: 0.216864, beta: 0.5,
    Lambda: 0.0521179, lam: 0.912393, T: 0.205356, Upsilon_d: 10.1466, Upsilon_T: 2.4, zeta0: 0.5,
    K_f: 5.19653}
