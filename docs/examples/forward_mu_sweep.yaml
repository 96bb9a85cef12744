# rotorid study: forward-flight identification at mu = 0.1, 0.2, 0.3 (issue 14; docs/results.md,
# "identification in forward flight"). Run from the repository root:
#   rotorid study --study docs/examples/forward_mu_sweep.yaml --workers 0
base: ../../configs/forward.yaml
layouts: [table3, gauges_accel]
grid:
  flight.advance_ratio: [0.2, 0.1, 0.3]   # mu = 0.2 (the targets) first
