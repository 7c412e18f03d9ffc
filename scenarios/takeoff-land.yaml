# A takeoff/land sequence as a reference: rest on the ground, climb to 1.5 m,
# hold 5 s, land. Starts on the simulator's ground (ground: true by default).
# Through the SITL pair the FC arms it when the pre-arm checks pass and holds the
# controller while it rests on the ground (docs/fc.md "Ground handling").
name: takeoff-land
description: Reference-driven takeoff to 1.5 m, 5 s hover, landing at the start point.
duration: 20
seed: 0
vehicle: vehicles/paper-quad.yaml
reference: {type: takeoff_land, position: [0, 0], altitude: 1.5, start: 1.0, hold: 5.0,
            speed: 0.5}
criteria:
  stays_airborne: {min_altitude: 1.3, start: 6, end: 10}
  lands_within: {time: 20, distance: 0.2}
