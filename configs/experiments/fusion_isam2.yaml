# Back-end fusion study (experiments/backend_fusion): iSAM2 with every source (sonar, wheels,
# IMU rotation + gravity direction, depth, hull surface) on weld-line dataset 1. The study
# switches sources off with --set sources.NAME=false to measure each alone and combined; the
# known start pose is always a prior. The back-end estimates the depth sensor's mission offset
# (backend.depth_bias, on by default), so a DepthPrior carries the white noise alone: the
# simulated sensor's 0.1 % of 30 m full scale = 0.03 m.
#   hullslam run configs/experiments/fusion_isam2.yaml --out runs/fusion_isam2_all
name: fusion_isam2
dataset: {scenario: ../scenarios/weld_line_ds1.yaml}
frontend:
  sonar_odometry: {n_f: 3}
sources: {sonar: true, wheels: true, imu: true, depth: true, hull_surface: true,
          depth_sigma_m: 0.03}
backend: {name: isam2}
