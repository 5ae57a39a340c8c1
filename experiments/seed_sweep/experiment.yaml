# One cell of the seed sweep: the weld-line mission simulated with the cell's seed, then the
# thesis's current system (dead_reckoning: min of the three wheel speeds, gyro heading) and
# iSAM2 fusing wheels, IMU, depth and hull-surface priors, over the identical recording and
# keyframes. Sonar odometry is off (see README.md).
#   hullslam run experiments/seed_sweep/experiment.yaml --out RUN --set seed=0
name: seed_sweep_ds1
# configs/scenarios/weld_line_ds1.yaml with a token sonar (64 x 128 at 2 Hz; nothing reads it).
dataset:
  scenario: ../../configs/scenarios/weld_line_ds1.yaml
  overrides: [sonar.n_beams=64, sonar.n_range_bins=128, sonar.rate_hz=2.0]
sources: {sonar: false}
backends:
  - {name: isam2}
  - {name: dead_reckoning}
