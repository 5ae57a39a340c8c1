# The quickstart with sonar odometry (configs/experiments/quickstart_pf.yaml: iSAM2, the filter
# at 500 particles, dead reckoning, every source) over 3 seeds: the sonar-on data point of the
# reduced comparison (RESULTS.md).
#   OMP_NUM_THREADS=1 hullslam sweep experiments/backend_comparison/sweep_quickstart.yaml --out /tmp/bc_quickstart --workers 1
name: backend_comparison_quickstart
base: ../../configs/experiments/quickstart_pf.yaml
seeds: {range: 3, start: 1}
