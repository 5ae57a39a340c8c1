# Back-end fusion study (experiments/backend_fusion): the current system (thesis eq. 7-1: min
# of the three wheel speeds, gyro heading) on weld-line dataset 1. It builds its own odometry
# from the raw wheel and IMU streams, so every source switch is off. The study's driver points
# it at a recording with --set dataset.scenario=null --set dataset.recording=REC.
#   hullslam run configs/experiments/fusion_dead_reckoning.yaml --out runs/fusion_dr
name: fusion_dead_reckoning
dataset: {scenario: ../scenarios/weld_line_ds1.yaml}
sources: {sonar: false, wheels: false, imu: false, depth: false, hull_surface: false}
backend: {name: dead_reckoning}
