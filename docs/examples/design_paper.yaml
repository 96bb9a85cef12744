# rotorid design-sensors --design docs/examples/design_paper.yaml   (docs/sensors.md)
# Which 4, 5, 6 sensors estimate the paper rotor's two lift inputs best?
base: paper                  # a config file (relative to this file) or a shipped config's name
k: [4, 5, 6]
criterion: logdet            # logdet (D-optimal) | trace (A-optimal) of the inputs' steady covariance
swap: true                   # exchange pass after greedy
candidates:                  # quantity x directions x stations (radius m from the hub centre)
  - quantity: strain         # r/R = 0.1 ... 0.9
    directions: [flap, lag]
    radii: [0.742, 1.484, 2.226, 2.968, 3.710, 4.452, 5.194, 5.936, 6.678]
  - quantity: acceleration   # r/R = 0.3, 0.5, 0.7, 0.9
    directions: [normal, chordwise]
    radii: [2.226, 3.710, 5.194, 6.678]
  - quantity: position       # the seed's Table 2 kinematics (fixed-frame z) and more
    directions: [z]
    frame: fixed
    bodies: [elem1, elem2, elem3, elem4]
  - quantity: velocity
    directions: [z]
    frame: fixed
    bodies: [elem1, elem2, elem3, elem4]
  - quantity: position       # in-plane (lag) displacement, hub-rotating axes
    directions: [y]
    frame: rotating
    bodies: [elem2, elem3, elem4]
verify:                      # Monte Carlo on Dask through the study engine
  draws: 4                   # noise seeds, the same for every layout
  seed: 3
  compare: [table2, table3, gauges]   # the base config's layouts, run alongside
  set:                       # every variant: a 6 s run (ramps 1 s) instead of the paper's 20 s
    simulation.duration: 6.0
