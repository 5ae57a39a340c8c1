# One cell of the sonar seed sweep: weld-line dataset 1 simulated with the cell's seed and the
# sonar at 1.25 Hz (registered frame to frame, 0.11 m apart, as in experiments/backend_fusion),
# then dead reckoning and iSAM2 fusing sonar odometry, wheels, IMU, depth and the hull surface,
# over the identical recording and keyframes (the sonar pair times).
#   hullslam run experiments/seed_sweep/experiment_sonar.yaml --out RUN --set seed=0
name: seed_sweep_ds1_sonar
dataset:
  scenario: ../../configs/scenarios/weld_line_ds1.yaml
  overrides: [sonar.rate_hz=1.25]
frontend: {sonar_odometry: {n_f: 1}}
sources: {sonar: true, wheels: true, imu: true, depth: true, hull_surface: true}
backends:
  - {name: isam2}
  - {name: dead_reckoning}
