# The current system (thesis eq. 7-1: min of the three wheel speeds, gyro heading) on the
# quickstart mission. The baseline uses only its own odometry, so every source switch is off;
# keyframes are chosen by the back-end's keyframe policy from the wheel rates.
#   hullslam run configs/experiments/quickstart_dead_reckoning.yaml --out runs/quickstart_dr
name: quickstart_dead_reckoning
dataset: {scenario: ../scenarios/quickstart.yaml}
sources: {sonar: false, wheels: false, imu: false, depth: false, hull_surface: false}
backend:
  name: dead_reckoning
  keyframes: {distance_m: 0.25, max_interval_s: 2.0}
