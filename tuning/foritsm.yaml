# Tuned by `fomav tune` (2026-12-20): scipy.optimize Nelder-Mead (adaptive),
# 296 of 296 flights of paper-nominal.yaml over 25.13 s (8 per searched coordinate),
# cost = ISE(x,y,z) + 1 ISE(phi,theta,psi) + 0.001 IADU_thrust + 0.01 IADU_torques
# (fomav/tuning.py): 0.16132 at the start, 0.10572 tuned.
# Started from the stored gains; searched this controller's tunable() box
# (log-scaled), y tied to x, theta to phi, PITCH to ROLL.
# Best of 3 starts (r0 the stored gains, the others random points of the box that fly):
# final costs r0 0.10572, r1 13.079, r2 0.20574; r0 kept.
# The disturbed scenarios use these gains unchanged.
# FORITSM gains (Labbadi et al. 2023, eqs. 57-84), per axis; docs/foritsm.md.
# Hand-chosen stable start (the optimiser, `fomav tune`, may rewrite this file).
# The paper's §5.1 values (NOTES 5: κ1 = 192, κ2 = 72, μ = 9/16, α = 0.2,
# Λ = 0.05, ζ0 = 0.5, Υ_d = 14, Υ_T = 2.4) make the cascade diverge on this
# vehicle (motor lag, 500 Hz sampling); the position loop here is ~5x slower
# than the attitude loop. mu is μ2 (on ė); μ1 = μ/(2-μ) follows Lemma 1.
limits: {tilt_max: 0.6, thrust_min: 0.05, thrust_max: 0.9}
command_filter: {omega: 17.3244, zeta: 1.0}
axes:
  x: {kappa1: 1.88533, kappa2: 1.57713, mu: 0.577598, sig_eps: 0.05, alpha: 0.236821, beta: 0.5, Lambda: 0.0325161,
    lam: 0.924214, T: 0.247005, Upsilon_d: 0.138881, Upsilon_T: 0.3, zeta0: 0.1, K_f: 1.76202}
  y: {kappa1: 1.88533, kappa2: 1.57713, mu: 0.577598, sig_eps: 0.05, alpha: 0.236821, beta: 0.5, Lambda: 0.0325161,
    lam: 0.924214, T: 0.247005, Upsilon_d: 0.138881, Upsilon_T: 0.3, zeta0: 0.1, K_f: 1.76202}
  z: {kappa1: 4.81006, kappa2: 2.33679, mu: 0.586752, sig_eps: 0.05, alpha: 0.221585, beta: 0.5, Lambda: 0.0749591,
    lam: 0.93748, T: 0.291957, Upsilon_d: 0.701968, Upsilon_T: 0.5, zeta0: 0.2, K_f: 6.64193}
  phi: {kappa1: 27.173, kappa2: 6.075, mu: 0.599518, sig_eps: 0.05, alpha: 0.229947, beta: 0.5, Lambda: 0.0403452,
    lam: 0.943388, T: 0.319637, Upsilon_d: 4.4496, Upsilon_T: 2.4, zeta0: 0.5, K_f: 4.33145}
  theta: {kappa1: 27.173, kappa2: 6.075, mu: 0.599518, sig_eps: 0.05, alpha: 0.229947, beta: 0.5,
    Lambda: 0.0403452, lam: 0.943388, T: 0.319637, Upsilon_d: 4.4496, Upsilon_T: 2.4, zeta0: 0.5,
    K_f: 4.33145}
  psi: {kappa1: 26.8255, kappa2: 5.01114, mu: 0.597497, sig_eps: 0.05, alpha: 0.241747, beta: 0.5,
    Lambda: 0.0665221, lam: 0.944717, T: 0.300912, Upsilon_d: 3.7795, Upsilon_T: 2.4, zeta0: 0.5,
    K_f: 6.44388}
