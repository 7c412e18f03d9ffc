# The paper's quadrotor (Labbadi et al. 2023, Table 1 and eq. 49), plus what the
# paper leaves out. Units SI. Frames: the paper's (world NWU z-up, body FLU,
# ZYX Euler); see docs/frames.md. Every value not in Table 1 is a documented
# choice (docs/model.md says why).
name: paper-quad
g: 9.8                       # Table 1, m/s^2
mass: 0.486                  # Table 1, kg
inertia:                     # Table 1, kg m^2 (printed with wrong units "m^-2 kg")
  Jxx: 3.8278e-3
  Jyy: 3.8278e-3
  Jzz: 7.6566e-3
rotor_inertia: 2.8385e-5     # Table 1, I_rr, kg m^2
drag:
  translational: {x: 0.01, y: 0.01, z: 0.01}           # Table 1, ϑ_x,y,z (N s/m in eq. 49's linear form)
  rotational: {phi: 0.012, theta: 0.012, psi: 0.012}   # Table 1, ϑ_φ,θ,ψ
  rotational_form: abs       # "abs": ϑ·η̇|η̇| (dissipative, default); "square": ϑ·η̇² as printed
rotors:
  thrust_coefficient: 2.9842e-5   # b, N s^2 (Table 1's b_N = 2.9842e-3 is off by 100: source model's value)
  drag_coefficient: 1.0e-6        # d, N m s^2 (choice: source 3.2320e-7, and 7.5e-7, cannot hold scenario 2; docs/model.md)
  omega_max: 346.0                # rad/s: thrust-to-weight 3.0
  omega_min: 0.0                  # rad/s
  time_constant: 0.015            # s, first-order motor lag on rotor speed
  # "+" layout as in the paper's source model; body FLU positions in m;
  # spin +1 = counter-clockwise seen from above (its reaction torque is -d ω² about z).
  # Ω_r = Σ -spin_i ω_i = -ω1 + ω2 - ω3 + ω4 (eq. 49's gyroscopic term).
  layout:
    - {x: 0.25, y: 0.0, spin: 1}     # motor 1: front
    - {x: 0.0, y: 0.25, spin: -1}    # motor 2: left
    - {x: -0.25, y: 0.0, spin: 1}    # motor 3: back
    - {x: 0.0, y: -0.25, spin: -1}   # motor 4: right
