# Wind: a mean wind with MIL-F-8785C Dryden turbulence (moderate) and two
# discrete "1 - cosine" gusts, acting through eq. (49)'s drag on the airspeed.
# The nominal helix of the paper's scenarios; seeded (same seed, same gusts).
# Table 1's translational drag (0.01 N s/m) would make a 4 m/s gust a push of
# 0.08 m/s^2; this file gives the vehicle the drag of a bluff 0.5 kg quadrotor
# (0.15 N s/m, vehicle_overrides; the controller keeps the vehicle file's 0.01).
name: wind-dryden-gusts
description: >-
  Paper helix in moderate Dryden turbulence (MIL-F-8785C, W20 = 15.4 m/s at 10 m,
  wind from the west) with a 4 m/s gust from the north at 8 s and a 3 m/s bump
  from the east at 16 s.
duration: 8*pi
seed: 7
rates: {physics: 1000, control: 500}
vehicle: vehicles/paper-quad.yaml
vehicle_overrides:
  drag: {translational: {x: 0.15, y: 0.15, z: 0.15}}
initial_state: {position: [0.8, 0.2, 0.8]}
reference:
  type: helix
  radius: 1.0
  omega: 0.5
  z0: 1.0
  climb: 0.1
  yaw: {offset: 0.0, amplitude: 0.5, omega: 0.5}
controller: {name: foritsm}
disturbances:
  - {type: dryden, intensity: moderate, altitude: 10, from: 270, label: turbulence}
  - {type: wind_gust, start: 8, end: 12, speed: 4.0, from: 0, rise: 1.0, label: gust N}
  - {type: wind_gust, start: 16, end: 20, speed: 3.0, from: 90, rise: 1.0, shape: bump,
     label: bump E}
criteria:
  max_position_rms: 0.5
  max_position_error: 1.2
  max_attitude_error: 0.6
