# The quickstart mission (5 m along the port flat side) through the full iSAM2 back-end:
# sonar odometry, wheel odometry, IMU, depth and hull-surface priors.
#   hullslam run configs/experiments/quickstart_isam2.yaml --out runs/quickstart_isam2
name: quickstart_isam2
dataset: {scenario: ../scenarios/quickstart.yaml}  # simulated into RUN/recording/
frontend:
  sonar_odometry: {n_f: 3}
sources: {sonar: true, wheels: true, imu: true, depth: true, hull_surface: true}
backend: {name: isam2}
