# FORITSM gains (Labbadi et al. 2023, eqs. 57-84), per axis; docs/foritsm.md.
# Hand-chosen stable start (the optimiser, `fomav tune`, may rewrite this file).
# The paper's §5.1 values (NOTES 5: κ1 = 192, κ2 = 72, μ = 9/16, α = 0.2,
# Λ = 0.05, ζ0 = 0.5, Υ_d = 14, Υ_T = 2.4) make the cascade diverge on this
# vehicle (motor lag, 500 Hz sampling); the position loop here is ~5x slower
# than the attitude loop. mu is μ2 (on ė); μ1 = μ/(2-μ) follows Lemma 1.
limits:
  tilt_max: 0.6       # rad, cone of the thrust vector
  thrust_min: 0.05    # fraction of the airframe's maximum thrust
  thrust_max: 0.9     # fraction; leaves torque headroom to the mixer
command_filter:       # φ_d, θ_d -> (value, rate, acceleration) for the inner loop
  omega: 30.0         # rad/s
  zeta: 1.0
axes:
  x: &pos {kappa1: 0.6, kappa2: 1.0, mu: 0.5625, sig_eps: 0.05, alpha: 0.2, beta: 0.5,
           Lambda: 0.05, lam: 0.9, T: 0.2, Upsilon_d: 1.0, Upsilon_T: 0.3, zeta0: 0.1, K_f: 2.0}
  y: *pos
  z: {kappa1: 2.0, kappa2: 2.5, mu: 0.5625, sig_eps: 0.05, alpha: 0.2, beta: 0.5,
      Lambda: 0.05, lam: 0.9, T: 0.2, Upsilon_d: 2.0, Upsilon_T: 0.5, zeta0: 0.2, K_f: 5.0}
  phi: &att {kappa1: 30.0, kappa2: 7.5, mu: 0.5625, sig_eps: 0.05, alpha: 0.2, beta: 0.5,
             Lambda: 0.05, lam: 0.9, T: 0.2, Upsilon_d: 14.0, Upsilon_T: 2.4, zeta0: 0.5, K_f: 5.0}
  theta: *att
  psi: {kappa1: 20.0, kappa2: 6.0, mu: 0.5625, sig_eps: 0.05, alpha: 0.2, beta: 0.5,
        Lambda: 0.05, lam: 0.9, T: 0.2, Upsilon_d: 14.0, Upsilon_T: 2.4, zeta0: 0.5, K_f: 5.0}
