# What was run on the shared 2-core machine (RESULTS.md), reduced from sweep.yaml: the 56 deg
# turn only, the ideal world, each realism part alone and all together at strength 1 (not 2),
# and seeds 1000-1001 (not ten); sweep_short_weld.yaml adds weld line 1, ideal and all parts.
# The same cells as sweep.yaml's (a cell's id depends only on its overrides).
#   nice -n 10 hullslam sweep experiments/robustness/sweep_short.yaml --out /tmp/robustness_turn --workers 2
#   nice -n 10 hullslam sweep experiments/robustness/sweep_short_weld.yaml --out /tmp/robustness_weld --workers 2
#   python experiments/robustness/report.py /tmp/robustness_turn /tmp/robustness_weld
name: robustness_short
base: experiment.yaml
grid:
  dataset.scenario:
    - ../../configs/scenarios/turn_56deg.yaml
  dataset.overrides:
      - [sonar.rate_hz=1.25]  # ideal
      - [sonar.rate_hz=1.25, realism.profile=realistic, 'realism.sources=[wheels]']
      - [sonar.rate_hz=1.25, realism.profile=realistic, 'realism.sources=[body]']
      - [sonar.rate_hz=1.25, realism.profile=realistic, 'realism.sources=[hull]']
      - [sonar.rate_hz=1.25, realism.profile=realistic, 'realism.sources=[depth]']
      - [sonar.rate_hz=1.25, realism.profile=realistic, 'realism.sources=[timing]']
      - [sonar.rate_hz=1.25, realism.profile=realistic, 'realism.sources=[calibration]']
      - [sonar.rate_hz=1.25, realism.profile=realistic]  # all together
seeds: {range: 2, start: 1000}
