# Tuned by `fomav tune` (2026-12-20): scipy.optimize Nelder-Mead (adaptive),
# 296 of 296 flights of paper-nominal.yaml over 25.13 s (8 per searched coordinate),
# cost = ISE(x,y,z) + 1 ISE(phi,theta,psi) + 0.001 IADU_thrust + 0.01 IADU_torques
# (fomav/tuning.py): 14.325 at the start, 13.079 tuned.
# Started from a random point (seed 0, within 0.2 of the stored gains, the first of 2 draws that flies); searched this controller's tunable() box
# (log-scaled), y tied to x, theta to phi, PITCH to ROLL.
# The disturbed scenarios use these gains unchanged.
# FORITSM gains (Labbadi et al. 2023, eqs. 57-84), per axis; docs/foritsm.md.
# Hand-chosen stable start (the optimiser, `fomav tune`, may rewrite this file).
# The paper's §5.1 values (NOTES 5: κ1 = 192, κ2 = 72, μ = 9/16, α = 0.2,
# Λ = 0.05, ζ0 = 0.5, Υ_d = 14, Υ_T = 2.4) make the cascade diverge on this
# vehicle (motor lag, 500 Hz sampling); the position loop here is ~5x slower
# than the attitude loop. mu is μ2 (on ė); μ1 = μ/(2-μ) follows Lemma 1.
limits: {tilt_max: 0.6, thrust_min: 0.05, thrust_max: 0.9}
command_filter: {omega: 6.69867, zeta: 1.0}
axes:
  x: {kappa1: 0.191589, kappa2: 14.5602, mu: 0.461518, sig_eps: 0.05, alpha: 0.147788, beta: 0.5,
    Lambda: 0.00948882, lam: 0.967932, T: 0.0384107, Upsilon_d: 1.44645, Upsilon_T: 0.3, zeta0: 0.1,
    K_f: 1.60394}
  y: {kappa1: 0.191589, kappa2: 14.5602, mu: 0.461518, sig_eps: 0.05, alpha: 0.147788, beta: 0.5,
    Lambda: 0.00948882, lam: 0.967932, T: 0.0384107, Upsilon_d: 1.44645, Upsilon_T: 0.3, zeta0: 0.1,
    K_f: 1.60394}
  z: {kappa1: 0.599051, kappa2: 12.8237, mu: 0.563572, sig_eps: 0.05, alpha: 0.0981881, beta: 0.5,
    Lambda: 0.0103652, lam: 0.976281, T: 1.75219, Upsilon_d: 10.6568, Upsilon_T: 0.5, zeta0: 0.2,
    K_f: 5.18305}
  phi: {kappa1: 47.9293, kappa2: 11.4461, mu: 0.419154, sig_eps: 0.05, alpha: 0.129786, beta: 0.5,
    Lambda: 0.0112386, lam: 0.888001, T: 1.41661, Upsilon_d: 65.1427, Upsilon_T: 2.4, zeta0: 0.5,
    K_f: 10.3012}
  theta: {kappa1: 47.9293, kappa2: 11.4461, mu: 0.419154, sig_eps: 0.05, alpha: 0.129786, beta: 0.5,
    Lambda: 0.0112386, lam: 0.888001, T: 1.41661, Upsilon_d: 65.1427, Upsilon_T: 2.4, zeta0: 0.5,
    K_f: 10.3012}
  psi: {kappa1: 2.37641, kappa2: 2.01111, mu: 0.748355, sig_eps: 0.05, alpha: 0.150932, beta: 0.5,
    Lambda: 0.047951, lam: 0.853614, T: 0.147778, Upsilon_d: 0.609045, Upsilon_T: 2.4, zeta0: 0.5,
    K_f: 14.996}
