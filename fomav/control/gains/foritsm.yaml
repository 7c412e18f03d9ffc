# Tuned by `fomav tune` (2026-12-14): scipy.optimize Nelder-Mead (adaptive),
# 160 of 160 flights of paper-nominal.yaml over 25.13 s,
# Pass 2 of 2; pass 1 (same method and budget) started from the hand-chosen gains: 0.33155 -> 0.22507.
# cost = ISE(x,y,z) + 1 ISE(phi,theta,psi) + 0.001 IADU_thrust + 0.01 IADU_torques
# (fomav/tuning.py): 0.22507 at the start, 0.16132 tuned.
# Started from the stored gains; searched this controller's tunable() box
# (log-scaled), y tied to x, theta to phi, PITCH to ROLL.
# The disturbed scenarios use these gains unchanged.
# FORITSM gains (Labbadi et al. 2023, eqs. 57-84), per axis; docs/foritsm.md.
# Hand-chosen stable start (the optimiser, `fomav tune`, may rewrite this file).
# The paper's §5.1 values (NOTES 5: κ1 = 192, κ2 = 72, μ = 9/16, α = 0.2,
# Λ = 0.05, ζ0 = 0.5, Υ_d = 14, Υ_T = 2.4) make the cascade diverge on this
# vehicle (motor lag, 500 Hz sampling); the position loop here is ~5x slower
# than the attitude loop. mu is μ2 (on ė); μ1 = μ/(2-μ) follows Lemma 1.
limits: {tilt_max: 0.6, thrust_min: 0.05, thrust_max: 0.9}
command_filter: {omega: 25.5629, zeta: 1.0}
axes:
  x: {kappa1: 1.36729, kappa2: 1.28282, mu: 0.565871, sig_eps: 0.05, alpha: 0.222236, beta: 0.5, Lambda: 0.028089,
    lam: 0.913442, T: 0.224453, Upsilon_d: 0.265968, Upsilon_T: 0.3, zeta0: 0.1, K_f: 1.76515}
  y: {kappa1: 1.36729, kappa2: 1.28282, mu: 0.565871, sig_eps: 0.05, alpha: 0.222236, beta: 0.5, Lambda: 0.028089,
    lam: 0.913442, T: 0.224453, Upsilon_d: 0.265968, Upsilon_T: 0.3, zeta0: 0.1, K_f: 1.76515}
  z: {kappa1: 3.78366, kappa2: 1.95336, mu: 0.570601, sig_eps: 0.05, alpha: 0.210043, beta: 0.5, Lambda: 0.0587641,
    lam: 0.920158, T: 0.236701, Upsilon_d: 1.33304, Upsilon_T: 0.5, zeta0: 0.2, K_f: 5.58099}
  phi: {kappa1: 23.6875, kappa2: 7.8492, mu: 0.578851, sig_eps: 0.05, alpha: 0.216808, beta: 0.5,
    Lambda: 0.067487, lam: 0.921336, T: 0.276005, Upsilon_d: 9.26228, Upsilon_T: 2.4, zeta0: 0.5,
    K_f: 4.48918}
  theta: {kappa1: 23.6875, kappa2: 7.8492, mu: 0.578851, sig_eps: 0.05, alpha: 0.216808, beta: 0.5,
    Lambda: 0.067487, lam: 0.921336, T: 0.276005, Upsilon_d: 9.26228, Upsilon_T: 2.4, zeta0: 0.5,
    K_f: 4.48918}
  psi: {kappa1: 24.4948, kappa2: 5.59099, mu: 0.582853, sig_eps: 0.05, alpha: 0.226655, beta: 0.5,
    Lambda: 0.0586374, lam: 0.919441, T: 0.229394, Upsilon_d: 7.63178, Upsilon_T: 2.4, zeta0: 0.5,
    K_f: 6.28787}
