# Feng, Han, Yu 2014 full-order SMC (the paper's ref. 12; eqs. 9-13), per axis;
# docs/baselines.md. Same surfaces and hand-chosen start as foritsm.yaml (the
# optimiser, `fomav tune`, may rewrite this file). mu is μ2; μ1 = μ/(2-μ).
limits:
  tilt_max: 0.6
  thrust_min: 0.05
  thrust_max: 0.9
command_filter:
  omega: 30.0
  zeta: 1.0
axes:
  x: &pos {kappa1: 0.6, kappa2: 1.0, mu: 0.5625, sig_eps: 0.05, T: 0.2,
           Upsilon_d: 1.0, Upsilon_T: 0.3, zeta0: 0.1}
  y: *pos
  z: {kappa1: 2.0, kappa2: 2.5, mu: 0.5625, sig_eps: 0.05, T: 0.2,
      Upsilon_d: 2.0, Upsilon_T: 0.5, zeta0: 0.2}
  phi: &att {kappa1: 30.0, kappa2: 7.5, mu: 0.5625, sig_eps: 0.05, T: 0.2,
             Upsilon_d: 14.0, Upsilon_T: 2.4, zeta0: 0.5}
  theta: *att
  psi: {kappa1: 20.0, kappa2: 6.0, mu: 0.5625, sig_eps: 0.05, T: 0.2,
        Upsilon_d: 14.0, Upsilon_T: 2.4, zeta0: 0.5}
