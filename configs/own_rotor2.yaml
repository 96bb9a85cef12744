# rotorid: a second rotor of our own (2 blades, R = 4.2 m, stiffer, 110 rpm, 5 deg), the seed's plain BDF1,
# feasible sensors (issue 15: the band's coverage on a rotor unlike the paper's).
# Values the seed leaves open (time step, duration, ramps, noise, Q, R, initial
# covariance, lift slope, damping) are chosen here; docs/model.md justifies each.

rotor:
  n_blades: 2
  radius: 4.200            # m
  hinges:                  # from the hub outwards (Table 1)
    - {kind: lag,   offset: 0.180, damping: 3.0e3}   # m, N m s/rad
    - {kind: flap,  offset: 0.200, damping: 3.0e3}
    - {kind: pitch, offset: 0.300}

blade:
  mass: 30.0               # kg
  chord: 0.30              # m
  length: 3.900            # m, pitch bearing to tip
  EA: 5.69e8               # N
  EIyy: 2.0e5              # N m^2
  EIzz: 6.0e5              # N m^2
  GJ: 8.4e5                # N m^2/rad

flight:
  rotor_speed_rpm: 110.0
  collective_deg: 5.0
  gravity: 9.81
  air_density: 1.225       # ISA sea level
  advance_ratio: 0.0       # hover

aero:
  lift_model: linear       # C_L = a alpha, as the seed
  lift_slope: 5.73         # 1/rad, NACA0012 at Re ~ 2e6 (0.1 / deg)
  drag_model: constant
  drag_coefficient: 0.008  # NACA0012 profile drag near alpha = 0
  inflow:
    model: uniform
    tolerance: 1.0e-12
    max_iterations: 50
    time_constant: 0.0

reference_model:
  engine: exudyn
  nodes_per_blade: 5       # the seed's MBDyn mesh (default 25: flap 2 converged, docs/modes.md)
  aero_gauss_points: 4
  spectral_radius: 0.8

user_model:
  bodies_per_blade: 4      # as the seed
  bdf_order: 1             # as the seed
  structural_damping: 1.0e-4
  newton_tolerance: 1.0e-10
  newton_max_iterations: 20
  corotating_bdf: false    # the seed's plain BDF1 (its numerical lag is model error the band must hold)

simulation:
  dt: 1.0e-3               # s
  duration: 6.0            # s
  gravity_ramp: 2.0        # s
  aero_ramp: 2.0           # s

sensors:
  layouts:
    table2:                # seed Table 2 (fixed frame)
      - {body: elem3, quantity: position, direction: z}
      - {body: elem4, quantity: position, direction: z}
      - {body: elem3, quantity: velocity, direction: z}
      - {body: elem4, quantity: velocity, direction: z}
    table3:                # seed Table 3 = Table 2 + elem4 y position
      - {body: elem3, quantity: position, direction: z}
      - {body: elem4, quantity: position, direction: z}
      - {body: elem4, quantity: position, direction: y}
      - {body: elem3, quantity: velocity, direction: z}
      - {body: elem4, quantity: velocity, direction: z}
    gauges:                # as the paper configs, at the same r/R
      - {quantity: strain, direction: flap, radius: 0.840}
      - {quantity: strain, direction: flap, radius: 1.680}
      - {quantity: strain, direction: flap, radius: 2.520}
      - {quantity: strain, direction: flap, radius: 3.360}
      - {quantity: strain, direction: lag, radius: 1.260}
      - {quantity: strain, direction: lag, radius: 2.520}
    gauges_accel:
      - {quantity: strain, direction: flap, radius: 0.840}
      - {quantity: strain, direction: flap, radius: 1.680}
      - {quantity: strain, direction: flap, radius: 2.520}
      - {quantity: strain, direction: flap, radius: 3.360}
      - {quantity: strain, direction: lag, radius: 1.260}
      - {quantity: strain, direction: lag, radius: 2.520}
      - {quantity: acceleration, direction: normal, radius: 2.940}
      - {quantity: acceleration, direction: chordwise, radius: 2.940}
      - {quantity: acceleration, direction: normal, radius: 3.780}
      - {quantity: acceleration, direction: chordwise, radius: 3.780}
    accel:                 # accelerometers only (with dummy measurements, filter.dummy_measurements)
      - {quantity: acceleration, direction: normal,    radius: 2.940}
      - {quantity: acceleration, direction: chordwise, radius: 2.940}
      - {quantity: acceleration, direction: normal,    radius: 3.780}
      - {quantity: acceleration, direction: chordwise, radius: 3.780}

noise:
  position_std: 1.0e-3     # m
  velocity_std: 1.0e-2     # m/s
  seed: 20201

filter:
  unknown_inputs: [elem3, elem4]
  q_position: 1.0e-12
  q_velocity: 1.0e-6       # m^2/s^2 per step: NIS within a factor 2 of n_y (docs/model.md)
  q_input: 1.0
  r_scale: 1.0
  p0_position: 1.0e-6
  p0_velocity: 1.0e-4
  p0_input: 1.0e4
  initial_input: 0.0
  initial_hinge_angles_deg: {}   # by hinge kind, deg, e.g. {flap: -1.7, lag: -1.8}
  dummy_measurements: [accel]   # acceleration-only layouts drift without them (docs/filter.md)
  dummy_std: 0.02          # m: elastic offset of elem3/elem4 from the hinged chord line (docs/results.md)

lift:
  n_stations: 50

report:
  dpi: 120
