# Seed study 1: the reference vehicle from 20 to 200 km/h (RMS lateral floor accelerations at the
# carbody centre and above both bogies). 25 s per run: 5 s transient + 20 s of statistics.
schema_version: 1
name: speed
description: Reference vehicle, speed 20-200 km/h in steps of 20 km/h
base: ../ref.yaml
set:
  simulation.duration: 25.0
  simulation.transient: 5.0
sweep:
  track.speed_kmh: {start: 20, stop: 200, step: 20}
seeds: 1
engine: reference
# RK4 step per point: 2.5 ms (the RMS agrees with 1 ms to < 0.06 %) unless the stability
# limit is lower: at 20 km/h the creep terms are stiff (limit 1.1 ms -> 0.83 ms here).
step: {auto: true, max: 0.0025, safety: 0.8}
report:
  points: [centre, front, rear]
  confidence: 0.95
  minimum: false      # the RMS rises with speed; no optimum to locate
  figure: true
