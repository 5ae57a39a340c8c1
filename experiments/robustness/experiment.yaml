# The robustness study (experiments/robustness): iSAM2 fusing every source against each
# source alone and dead reckoning, on a scenario whose realism the sweep switches on part by
# part (dataset.overrides). Alone, this runs the ideal turn (sonar at 1.25 Hz):
#   hullslam run experiments/robustness/experiment.yaml --out runs/robustness_turn
name: robustness
dataset: {scenario: ../../configs/scenarios/turn_56deg.yaml, overrides: [sonar.rate_hz=1.25]}
frontend:
  sonar_odometry: {n_f: 1}  # frame to frame: the sweep runs the sonar at 1.25 Hz
sources: {sonar: true, wheels: true, imu: true, depth: true, hull_surface: true}
backends:
  - {name: isam2}                                          # fuses every source
  # the wheel scale as it was before this study (a random walk, the turn's creep floor
  # replaced by the 1 % residual): the diagnosis of RESULTS.md
  - {name: isam2, label: isam2_before, wheel_scale: {random_walk_sigma_per_sqrt_s: 0.003,
                                                     residual_turn_floor_frac: 0.01}}
  - {name: odometry_only, source: sonar, label: sonar_only}
  - {name: odometry_only, source: wheels, label: wheels_only}
  - {name: dead_reckoning}                                 # wheels + gyro (thesis eq. 7-1)
