# Relocalisation with iSAM2 (experiments/relocalisation/README.md): the same coarse start as
# pf.yaml (the prior's mean at s = 145 m, 6 m 1-sigma along the lane), the same detector and
# a-priori map; the graph takes the object stage's gated, jointly consistent associations
# (the only ones a single estimate can make).
#   hullslam run experiments/relocalisation/isam2.yaml --out RUN --set "dataset.overrides=[mission.start.s_m=140]"
name: relocalisation_isam2
dataset:
  scenario: ../../configs/scenarios/objects_relocalisation.yaml
  stream: true
  start: {s_m: 145.0, sigma_s_m: 6.0, sigma_g_m: 0.05, sigma_heading_deg: 1.0}
# The map's accuracy: 2 cm, 1 sigma (the simulator's map is exact; a general-arrangement
# drawing's would go here), for the object stage's gate and priors and the filter's map.
# (Set on seed 1 while the filter still updated the map's objects from its own sightings:
# with the 5 cm default the cloud dragged them 0.3 m along the lane in 20 m.)
frontend:
  sonar_odometry: {n_f: 1}
  objects: {association: {map_sigma_m: 0.02}}
sources: {sonar: true, wheels: true, imu: true, depth: true, hull_surface: true, objects: true}
backend: {name: isam2}
evaluation: {online: true}
