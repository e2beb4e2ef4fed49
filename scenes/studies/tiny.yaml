# A tiny study for tests and smoke checks: 3 points x 2 realisations of 3 s (1 s transient).
schema_version: 1
name: tiny
description: Smoke test, c_yc at 200 km/h, 3 s runs
base: ../ref.yaml
set:
  simulation.duration: 3.0
  simulation.transient: 1.0
sweep:
  vehicle.c_yc: [5000.0, 15205.0, 40000.0]
seeds: 2
engine: reference
step: {auto: true, max: 0.0025, safety: 0.8}
report:
  minimum: true
  figure: true
