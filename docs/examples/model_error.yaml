# rotorid study --study docs/examples/model_error.yaml   (docs/studies.md, "Model error")
# Is the estimate robust to a 10 % flap-stiffness error of the user's model?
base: paper
layouts: [table2, gauges]
set:
  simulation.duration: 4.0          # s (ramps 1 s); the paper runs 20 s
grid:                                # the user model and the filter believe EIyy x factor;
  user_model.parameter_scale.EIyy: [0.9, 1.0, 1.1]   # the reference keeps the true one
