# Relocalisation with the particle filter (experiments/relocalisation/README.md): the start is
# known only coarsely, somewhere along a 20 m lane at a known depth (the prior's mean at the
# lane's centre s = 145 m, 6 m 1-sigma along it; depth and heading known), and the filter
# finds itself on the a-priori map (objects.yaml) from the real detector's sightings, which
# it associates itself (sightings: all; maximum likelihood, no new landmarks). relocalise:
# it notices when the sightings stop matching the map (a kidnapping) and re-spreads
# particles onto sighting-object pairs.
#   hullslam run experiments/relocalisation/pf.yaml --out RUN --set "dataset.overrides=[mission.start.s_m=140]"
name: relocalisation_pf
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
  objects: {sightings: all, association: {map_sigma_m: 0.02}}
sources: {sonar: true, wheels: true, imu: true, depth: true, hull_surface: true, objects: true}
backend:
  name: particle_filter
  particles: 2000
  data_association: maximum_likelihood
  new_landmarks: false
  map_sigma_m: 0.02
  relocalise: {enabled: true}
evaluation: {online: true}
