# Hunting: the reference vehicle (Table 1, every key not written here is its default) at 320 km/h,
# well above its critical speed, on an ideal track, started with the leading wheelset 3 mm off
# centre. Replay it with `mbsrail replay logs/<run>/run.mcap`.
#
# Why it hunts: a coned wheelset that runs off centre rolls on unequal radii and steers back
# (kinematic oscillation); the creep forces that damp this motion fall with speed (they scale
# with 1/V), while the primary longitudinal stiffness k_xb that couples wheelset yaw to the bogie
# feeds energy into it. Linearised about centred running (eigenvalues of the reference engine's
# Jacobian), the least-damped mode, a bogie/wheelset hunting mode at about 4.6 Hz, loses its
# damping at about 255 km/h with these parameters; with Polach's non-linear creep law a 3 mm start
# grows only from about 267 km/h on (a speed scan; tests/engines/test_dynamics.py checks decay at 230 km/h
# and growth at 300 km/h). At 320 km/h it grows with about +3 1/s
# (5 Hz) until the wheelsets use up the flange clearance (+-sigma/2 = 6 mm): the flange force
# (rail stiffness k_yr) and the saturating Polach creep forces then cap the motion in a limit
# cycle of about 7 mm amplitude with flange impacts of about 100 kN on every wheelset, front
# and rear bogie alike. The same start at 220 km/h decays to under a micrometre.
#
# The track has no irregularity (spectrum: none) so that what the plots show is the
# self-excited motion alone: the 3 mm start is the only disturbance.
schema_version: 1
name: hunting
description: Reference vehicle at 320 km/h (above its ~255-267 km/h critical speed), ideal track, 3 mm initial offset of wheelset 1; flange-limited hunting limit cycle
track:
  speed_kmh: 320.0
  irregularity:
    spectrum: none
simulation:
  engine: reference
  duration: 12.0
  transient: 6.0
  step: 0.001
  output_rate: 200.0
  initial: {wheelset1/y: 0.003}
output:
  log_rate: 100.0
