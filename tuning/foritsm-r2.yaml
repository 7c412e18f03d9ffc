# Tuned by `fomav tune` (2026-12-20): scipy.optimize Nelder-Mead (adaptive),
# 296 of 296 flights of paper-nominal.yaml over 25.13 s (8 per searched coordinate),
# cost = ISE(x,y,z) + 1 ISE(phi,theta,psi) + 0.001 IADU_thrust + 0.01 IADU_torques
# (fomav/tuning.py): 2.9722 at the start, 0.20574 tuned.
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
command_filter: {omega: 18.215, zeta: 1.0}
axes:
  x: {kappa1: 3.39871, kappa2: 2.9321, mu: 0.681112, sig_eps: 0.05, alpha: 0.421575, beta: 0.5, Lambda: 0.00151776,
    lam: 0.812479, T: 1.19018, Upsilon_d: 0.451505, Upsilon_T: 0.3, zeta0: 0.1, K_f: 1.35272}
  y: {kappa1: 3.39871, kappa2: 2.9321, mu: 0.681112, sig_eps: 0.05, alpha: 0.421575, beta: 0.5, Lambda: 0.00151776,
    lam: 0.812479, T: 1.19018, Upsilon_d: 0.451505, Upsilon_T: 0.3, zeta0: 0.1, K_f: 1.35272}
  z: {kappa1: 2.49287, kappa2: 0.635276, mu: 0.485248, sig_eps: 0.05, alpha: 0.276875, beta: 0.5,
    Lambda: 0.184581, lam: 0.805105, T: 0.715022, Upsilon_d: 3.25653, Upsilon_T: 0.5, zeta0: 0.2,
    K_f: 4.8946}
  phi: {kappa1: 19.1232, kappa2: 8.08733, mu: 0.634814, sig_eps: 0.05, alpha: 0.111003, beta: 0.5,
    Lambda: 0.0110344, lam: 0.966684, T: 0.145866, Upsilon_d: 27.9525, Upsilon_T: 2.4, zeta0: 0.5,
    K_f: 19.2012}
  theta: {kappa1: 19.1232, kappa2: 8.08733, mu: 0.634814, sig_eps: 0.05, alpha: 0.111003, beta: 0.5,
    Lambda: 0.0110344, lam: 0.966684, T: 0.145866, Upsilon_d: 27.9525, Upsilon_T: 2.4, zeta0: 0.5,
    K_f: 19.2012}
  psi: {kappa1: 2.85394, kappa2: 39.736, mu: 0.563003, sig_eps: 0.05, alpha: 0.216801, beta: 0.5,
    Lambda: 0.225938, lam: 0.897575, T: 0.304193, Upsilon_d: 1.70745, Upsilon_T: 2.4, zeta0: 0.5,
    K_f: 2.19043}
