# What was run on the shared 2-core machine (RESULTS.md): sweep.yaml's two short scenes and
# its first three seeds, the same cells (a cell's id depends only on its overrides).
#   nice -n 10 hullslam sweep experiments/robustness/sweep_short.yaml --out /tmp/robustness_short --workers 1
#   python experiments/robustness/report.py /tmp/robustness_short
name: robustness_short
base: experiment.yaml
grid:
  dataset.scenario:
    - ../../configs/scenarios/weld_line_ds1.yaml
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
      - [sonar.rate_hz=1.25, realism.profile=realistic, 'realism.sources=[wheels]', realism.strength=2]
      - [sonar.rate_hz=1.25, realism.profile=realistic, 'realism.sources=[body]', realism.strength=2]
      - [sonar.rate_hz=1.25, realism.profile=realistic, 'realism.sources=[hull]', realism.strength=2]
      - [sonar.rate_hz=1.25, realism.profile=realistic, 'realism.sources=[depth]', realism.strength=2]
      - [sonar.rate_hz=1.25, realism.profile=realistic, 'realism.sources=[timing]', realism.strength=2]
      - [sonar.rate_hz=1.25, realism.profile=realistic, 'realism.sources=[calibration]', realism.strength=2]
      - [sonar.rate_hz=1.25, realism.profile=realistic, realism.strength=2]  # all together
seeds: {range: 3, start: 1000}
