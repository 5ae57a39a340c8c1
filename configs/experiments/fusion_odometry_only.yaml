# Back-end fusion study (experiments/backend_fusion): one odometry source chained from the
# known start pose, no fusion, on weld-line dataset 1. backend.source is "wheels" (the tricycle
# preintegration of all three encoders and the steering) or "sonar" (set sources.sonar=true).
#   hullslam run configs/experiments/fusion_odometry_only.yaml --out runs/fusion_odo_wheels
#   hullslam run configs/experiments/fusion_odometry_only.yaml --out runs/fusion_odo_sonar \
#     --set backend.source=sonar --set sources.sonar=true --set sources.wheels=false
name: fusion_odometry_only
dataset: {scenario: ../scenarios/weld_line_ds1.yaml}
frontend:
  sonar_odometry: {n_f: 3}
sources: {sonar: false, wheels: true, imu: false, depth: false, hull_surface: false}
backend: {name: odometry_only, source: wheels}
