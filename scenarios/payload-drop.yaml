# Payload drop: the vehicle carries 0.1 kg (vehicle_overrides: 0.586 kg in all)
# and releases it at 10 s. The flight controller is not told either way: its
# airframe is the vehicle file's (0.486 kg), so it flies 20 % heavy until the drop.
name: payload-drop
description: >-
  Hover at 1.5 m carrying 0.1 kg (and 1e-4 kg m^2 about x, y), released at 10 s;
  the controller's model is the empty vehicle throughout.
duration: 20
seed: 0
vehicle: vehicles/paper-quad.yaml
vehicle_overrides:
  mass: 0.586
  inertia: {Jxx: 3.9278e-3, Jyy: 3.9278e-3}
initial_state: {position: [0, 0, 1.5]}
reference: {type: hover, position: [0, 0, 1.5], yaw: 0}
controller: {name: foritsm}
disturbances:
  - {type: payload_drop, start: 10, mass: 0.1, inertia: [1.0e-4, 1.0e-4, 0.0], label: release}
criteria:
  max_position_error: 0.5
  rms: {z: 0.15}
  stays_airborne: {min_altitude: 1.0, start: 2}
