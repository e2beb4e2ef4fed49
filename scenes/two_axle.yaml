# A two-axle vehicle: the carbody on two wheelsets through the primary suspension, no bogies
# (issue 18 item 2: the model is data; the seed's bogie coach, scenes/ref.yaml, stays the default).
# No published full parameter set of a two-axle vehicle was at hand, so this is a consistent set
# derived from the seed's Table 1 (Dumitriu, the source of scenes/ref.yaml); where each number
# comes from:
# - the wheelsets, the axle boxes and the contact: the seed's Table 1 and sec. 4 unchanged (the
#   same wheelset on the same S78 / UIC 60 contact, the same primary spring-dampers per axle box);
# - m_c: chosen so that the static wheel load equals the seed's, Q0 = (m_c + 2 m_w) g / 4 =
#   (34000 + 2*3200 + 4*1650) g / 8 = 57.63 kN, i.e. m_c = 23500 - 2*1650 = 20200 kg (a laden
#   two-axle wagon of 23.5 t, 11.75 t per axle); Hertz and Kalker constants are then the seed's;
# - a_c = 4.5 m: a 9 m wheelbase, a round value chosen in the range of two-axle wagons (an
#   assumption, not a published value);
# - J_xc, J_zc: the carbody as a uniform box 14 m long, 2.8 m wide, 2.6 m high (assumed),
#   J_zc = m_c (14^2 + 2.8^2) / 12 = 343131 kg m2, J_xc = m_c (2.8^2 + 2.6^2) / 12 = 24577 kg m2;
# - h_c = 1.5 m: the carbody CoM above the axles (assumed; 1.96 m above the rail);
# - the bogie and secondary keys are not used by a two-axle vehicle and keep their defaults.
# Floor points: floor/centre at the carbody centre, floor/front and floor/rear above the axles
# (x = +-a_c), at output.floor_height from the carbody CoM.
schema_version: 1
name: two_axle
description: Two-axle vehicle (Table 1 wheelsets and axle boxes, 20.2 t carbody, 9 m wheelbase), 100 km/h, ORE B176 low
vehicle:
  type: two_axle
  m_c: 20200.0      # kg, Q0 as the seed's (above)
  m_w: 1650.0       # Table 1
  J_xc: 24577.0     # kg m2, uniform box (above)
  J_zc: 343131.0
  J_xw: 928.125     # Table 1
  J_zw: 928.125
  J_yw: 349.14
  a_c: 4.5          # m, half wheelbase
  h_c: 1.5          # m, carbody CoM above the axles
  b_b: 1.0          # Table 1
  k_xb: 35.0e6      # per axle box, Table 1
  k_yb: 2.5e6
  k_zb: 1.1e6
  c_xb: 25.0e3
  c_yb: 8942.5
  c_zb: 13052.5
contact:
  r_0: 0.4598
  e_0: 0.754
  gamma_0: 0.0495
  rho_w: 0.5
  rho_r: 0.3
  gamma_e: 0.1237
  mu: 0.36
  E: 2.1e11
  nu: 0.3
  sigma: 0.012
  k_yr: 100.0e6
  creep_law: polach
track:
  speed_kmh: 100.0
  irregularity:
    spectrum: ore_b176_low
    wavelength_min: 3.0
    wavelength_max: 150.0
    harmonics: 1000
    seed: 1
simulation:
  # the reference engine (fast); the Exudyn engine builds its bodies and connectors from the same
  # elements and agrees: `mbsrail crosscheck scenes/two_axle.yaml --hunting-speed 450` (above this
  # vehicle's linear critical speed, 415 km/h: `mbsrail stability scenes/two_axle.yaml --to 600`)
  engine: reference
  duration: 25.0
  transient: 5.0
  step: 0.005
  output_rate: 200.0
output:
  floor_height: -0.96
