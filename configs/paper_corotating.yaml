# rotorid: the paper case with the co-rotating BDF1 (beyond the seed: no numerical lag bias).
# Values the seed leaves open (time step, duration, ramps, noise, Q, R, initial
# covariance, lift slope, damping) are chosen here; docs/model.md justifies each.
# Exponents carry a sign (5.69e+8), so YAML 1.1 readers (yaml.safe_load) read numbers too.

rotor:
  n_blades: 2
  radius: 7.420            # m, hub centre to tip (Table 1)
  hinges:                  # from the hub outwards (Table 1)
    - {kind: lag,   offset: 0.269, damping: 7.5e+3}   # m, N m s/rad
    - {kind: flap,  offset: 0.289, damping: 7.5e+3}
    - {kind: pitch, offset: 0.432}

blade:
  mass: 82.76              # kg (Table 1)
  chord: 0.537             # m
  length: 6.988            # m, pitch bearing to tip
  EA: 5.69e+8              # N
  EIyy: 4.0e+5             # N m^2
  EIzz: 4.0e+5             # N m^2
  GJ: 8.4e+5               # N m^2/rad

flight:
  rotor_speed_rpm: 60.0    # Section 5
  collective_deg: 3.0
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
  corotating_bdf: true     # BDF on hub-rotating components: exact for rigid rotation

simulation:
  dt: 1.0e-3               # s
  duration: 12.0           # s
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
    gauges:                # flap strain at r/R 0.2 0.4 0.6 0.8, lag strain at 0.3 0.6 (docs/sensors.md)
      - {quantity: strain, direction: flap, radius: 1.484}
      - {quantity: strain, direction: flap, radius: 2.968}
      - {quantity: strain, direction: flap, radius: 4.452}
      - {quantity: strain, direction: flap, radius: 5.936}
      - {quantity: strain, direction: lag,  radius: 2.226}
      - {quantity: strain, direction: lag,  radius: 4.452}
    gauges_accel:          # gauges + normal and chordwise accelerometers at r/R 0.7, 0.9
      - {quantity: strain, direction: flap, radius: 1.484}
      - {quantity: strain, direction: flap, radius: 2.968}
      - {quantity: strain, direction: flap, radius: 4.452}
      - {quantity: strain, direction: flap, radius: 5.936}
      - {quantity: strain, direction: lag,  radius: 2.226}
      - {quantity: strain, direction: lag,  radius: 4.452}
      - {quantity: acceleration, direction: normal,    radius: 5.194}
      - {quantity: acceleration, direction: chordwise, radius: 5.194}
      - {quantity: acceleration, direction: normal,    radius: 6.678}
      - {quantity: acceleration, direction: chordwise, radius: 6.678}
    accel:                 # accelerometers only (with dummy measurements, filter.dummy_measurements)
      - {quantity: acceleration, direction: normal,    radius: 5.194}
      - {quantity: acceleration, direction: chordwise, radius: 5.194}
      - {quantity: acceleration, direction: normal,    radius: 6.678}
      - {quantity: acceleration, direction: chordwise, radius: 6.678}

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
  p0_input: 1.0e+4
  initial_input: 0.0
  initial_hinge_angles_deg: {}   # by hinge kind, deg, e.g. {flap: -1.7, lag: -1.8}
  dummy_measurements: [accel]   # acceleration-only layouts drift without them (docs/filter.md)
  dummy_std: 0.02          # m: elastic offset of elem3/elem4 from the hinged chord line (docs/results.md)

lift:
  n_stations: 50

report:
  dpi: 120

output:                    # what the artefacts keep (docs/artefacts.md, "Store")
  store: full              # full | summary
  float32: false           # time histories as 32-bit floats
