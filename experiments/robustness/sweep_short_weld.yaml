# What was run on the shared 2-core machine (RESULTS.md), reduced from sweep.yaml: weld line 1,
# the ideal world and all realism parts together at strength 1, seeds 1000-1001 (sweep_short.yaml
# has the turn with each part alone). Commands: see sweep_short.yaml.
name: robustness_short_weld
base: experiment.yaml
grid:
  dataset.scenario:
    - ../../configs/scenarios/weld_line_ds1.yaml
  dataset.overrides:
      - [sonar.rate_hz=1.25]  # ideal
      - [sonar.rate_hz=1.25, realism.profile=realistic]  # all together
seeds: {range: 2, start: 1000}
