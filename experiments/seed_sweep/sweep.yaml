# 20 seeds x {isam2, dead_reckoning} on the thesis weld-line dataset 1 (see README.md).
#   hullslam sweep experiments/seed_sweep/sweep.yaml --out /tmp/seed_sweep --workers 1
name: seed_sweep_ds1
base: experiment.yaml
seeds: {range: 20}
