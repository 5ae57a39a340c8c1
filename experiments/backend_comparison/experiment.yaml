# One cell of the back-end comparison (README.md): a simulated mission, then iSAM2, the particle
# filter at 100, 300 and 1000 particles and dead reckoning over the identical recording,
# keyframes and constraint stream (wheels, IMU, depth, hull surface; sonar odometry off: see
# README.md). The sweep sets the scenario and the seed.
#   hullslam run experiments/backend_comparison/experiment.yaml --out RUN --set seed=0
name: backend_comparison
# A token sonar (64 x 128 at 2 Hz; nothing reads it).
dataset:
  scenario: ../../configs/scenarios/weld_line_ds1.yaml
  overrides: [sonar.n_beams=64, sonar.n_range_bins=128, sonar.rate_hz=2.0]
sources: {sonar: false}
evaluation: {nees: true}
backends:
  - {name: isam2}
  - {name: particle_filter, particles: 100, label: pf_100}
  - {name: particle_filter, particles: 300, label: pf_300}
  - {name: particle_filter, particles: 1000, label: pf_1000}
  - {name: dead_reckoning}
