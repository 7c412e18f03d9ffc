# Sim-link faults in real time: 10 ms +- 5 ms latency both ways all flight,
# 5 % random loss from 5 s, and Gilbert-Elliott loss bursts (mean 5 datagrams)
# from 10 s. Delays are wall-clock seconds in real time (docs/sim.md).
name: link-loss-latency-realtime
description: >-
  Hover-and-step in real time over a lossy, late sim link.
duration: 15
seed: 11
mode: realtime
speed: 1.0
vehicle: vehicles/paper-quad.yaml
initial_state: {position: [0, 0, 1]}
reference:
  type: step
  position: [0, 0, 1]
  steps:
    - {t: 4, position: [1, 0, 1]}
    - {t: 9, position: [1, 1, 1.5]}
controller: {name: foritsm}
link_faults:
  - {type: latency, link: sim, direction: both, delay: 0.010, jitter: 0.005, label: latency}
  - {type: loss, link: sim, direction: both, start: 5, probability: 0.05, label: loss}
  - {type: burst, link: sim, direction: out, start: 10, probability: 0.01, length: 5,
     label: bursts}
criteria:
  max_position_error: 1.5
  stays_airborne: {min_altitude: 0.3}
