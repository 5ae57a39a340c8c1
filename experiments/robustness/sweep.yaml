# Each realism part alone and all together, at strength 1 (the realistic profile's defaults)
# and 2, on weld line 1, the 56 deg turn and a 190 m lawn-mower section, 10 seeds per cell:
# iSAM2 against sonar only, wheels only and dead reckoning (experiment.yaml). The sonar runs
# at 1.25 Hz frame to frame (as in experiments/backend_fusion: an eighth of the frames to
# render, the same ~11 cm between keyframes on weld line 1).
#   nice -n 10 hullslam sweep experiments/robustness/sweep.yaml --out /tmp/robustness --workers 1
#   python experiments/robustness/report.py /tmp/robustness
name: robustness
base: experiment.yaml
grid:
  dataset.scenario:
    - ../../configs/scenarios/weld_line_ds1.yaml
    - ../../configs/scenarios/turn_56deg.yaml
    - lawnmower_200m.yaml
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
seeds: {range: 10, start: 1000}
