# 20 seeds x {isam2 with sonar odometry, dead_reckoning} on the thesis weld-line dataset 1.
#   hullslam sweep experiments/seed_sweep/sweep_sonar.yaml --out /tmp/seed_sweep_sonar --workers 2
name: seed_sweep_ds1_sonar
base: experiment_sonar.yaml
seeds: {range: 20}
