# The seed's reference vehicle (as scenes/ref.yaml) at 120 km/h on a reverse curve (issue 19
# item 8): an 800 m curve to the left, one clothoid transition through straight track into an
# 800 m curve to the right, both with 100 mm cant (a_nc = 0.74 m/s^2, 112 mm deficiency).
# Every key not written here takes its documented default (see mbsrail/scene/schema.py); the fully
# resolved scene is written to each run folder as scene.yaml.
schema_version: 1
name: route
description: "Reference vehicle at 120 km/h on a reverse curve: 800 m left, 120 m transition, 800 m right, 100 mm cant, ORE B176 low"
vehicle:
  m_c: 34000.0      # kg
  m_b: 3200.0
  m_w: 1650.0
  J_xc: 57460.0     # kg m2
  J_zc: 2456500.0
  J_xb: 3200.0
  J_zb: 5000.0
  J_xw: 928.125
  J_zw: 928.125
  J_yw: 349.14
  a_c: 9.5          # m (2a_c = 19 m)
  a_b: 1.28         # m (2a_b = 2.56 m)
  h_c: 1.3
  h_b1: 0.25
  h_b2: 0.2
  b_c: 1.0
  b_b: 1.0
  k_xc: 170.0e3     # N/m per element (Table 1: 2k_xc = 340 kN/m)
  k_yc: 170.0e3     # 2k_yc = 340 kN/m
  k_zc: 600.0e3     # 2k_zc = 1.2 MN/m
  k_phic: 10.0e3    # N m/rad
  c_xc: 25.0e3      # N s/m per damper (2c_xc = 50 kNs/m)
  c_yc: 15205.0     # one lateral damper per bogie
  c_zc: 17220.0     # 2c_zc = 34.44 kNs/m
  k_xb: 35.0e6      # per axle box (4k_xb = 140 MN/m)
  k_yb: 2.5e6       # 4k_yb = 10 MN/m
  k_zb: 1.1e6       # 4k_zb = 4.4 MN/m
  c_xb: 25.0e3      # 4c_xb = 100 kNs/m
  c_yb: 8942.5      # 4c_yb = 35.77 kNs/m
  c_zb: 13052.5     # 4c_zb = 52.21 kNs/m
contact:
  r_0: 0.4598
  e_0: 0.754
  gamma_0: 0.0495
  rho_w: 0.5
  rho_r: 0.3
  gamma_e: 0.1237   # as the seed states; 'derived' gives eq. 3.10 with erratum E3 (0.1301)
  mu: 0.36
  E: 2.1e11
  nu: 0.3
  sigma: 0.012      # flange clearance
  k_yr: 100.0e6     # rail lateral stiffness
  creep_law: polach
track:
  speed_kmh: 120.0
  route:
    sections:               # 880 m
      - {type: straight, length: 50.0}
      - {type: transition, length: 80.0}
      - {type: curve, length: 250.0, radius: 800.0, cant: 0.100, direction: left}
      - {type: transition, length: 120.0}  # curvature and cant from the left curve's to the right one's
      - {type: curve, length: 250.0, radius: 800.0, cant: 0.100, direction: right}
      - {type: transition, length: 80.0}
      - {type: straight, length: 50.0}
  irregularity:
    spectrum: ore_b176_low
    wavelength_min: 3.0
    wavelength_max: 150.0
    harmonics: 1000
    seed: 1
simulation:
  engine: reference   # Exudyn runs it too (--set simulation.engine=exudyn); the frequency engine does not
  duration: 27.0
  transient: 2.0
  step: 0.005
  output_rate: 200.0
output:
  floor_height: -0.96
