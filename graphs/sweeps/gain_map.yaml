# Which natural frequencies of the pendulum control balance graphs/sim.yaml, and how well
# the tip follows the square (thesis 3.2): a 6 x 6 map, log-spaced around the thesis's
# first guess (0.159 / 1.59 Hz) and best gains (0.915 / 3.183 Hz), both marked on the plot.
#   blockflow sweep graphs/sweeps/gain_map.yaml -o gain_map.parquet --plot gain_map.png
sweep:
  graph: ../sim.yaml
  vary:
    pendulum.tip.f0: log:0.15:1.5:6
    pendulum.angle.f0: log:1.5:6:6
  plot: {metric: scenario.rms_tip_error_square_m}
