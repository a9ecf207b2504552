# The thesis's chapter-3 comparison (3.2.1 vs 3.2.2) on graphs/sim.yaml: the first-guess
# gains (0.159 Hz / 1.59 Hz, D = 0.7, no kd divisor: tip kp = 1, kd = 1.4; angle kp = 100,
# kd = 14) against the best simulation's (0.915 Hz / 3.183 Hz, D = 1, angle kd / 20: the
# graph's own). Both balance; the first guess tracks the square clearly worse (Fig. 44, 45).
#   blockflow sweep graphs/sweeps/thesis_3_2.yaml -o thesis_3_2.parquet
sweep:
  graph: ../sim.yaml
  cases:
    first guess (3.2.1):
      pendulum.tip: {f0: 0.159, D: 0.7, kd_divisor: 1}
      pendulum.angle: {f0: 1.59, D: 0.7, kd_divisor: 1}
    best simulation (3.2.2): {}
  metrics: ["scenario.rms_tip_error_*", "scenario.max_tip_error_square_m", "scenario.max_phi_*",
            "scenario.recovery*", "scenario.rod"]
