# Reduced back-end comparison (README.md): weld-line dataset 1 and the 56 deg turn, 3 seeds each
# (the issue's study: also the 1 km lawn-mower, 20 seeds; the command for it is in README.md).
#   OMP_NUM_THREADS=1 hullslam sweep experiments/backend_comparison/sweep.yaml --out /tmp/backend_comparison --workers 1
name: backend_comparison
base: experiment.yaml
grid:
  dataset.scenario: [../../configs/scenarios/weld_line_ds1.yaml, ../../configs/scenarios/turn_56deg.yaml]
seeds: {range: 3}
