# A section of the 1 km lawn-mower with its lane revisits and map objects (README.md): the
# scenario configs/scenarios/lawnmower_1km.yaml (same hull, world, objects, speed and events)
# cut by its mission area to s 100-125 m, g 6.2-8.0 m: three 25 m lanes 0.9 m apart on the
# flat port side, past the grating sea_chest_3 (s 108, g 8.3), with sea_chest_1 and anode_4
# in range; 79 m of the 1.1 km, 398 s (the scenario's slip and encoder faults come later,
# so none happens here). Sonar at 2 Hz, every frame a keyframe (the rate of
# experiments/loop_closure; the sonar's real rate is 10 Hz). iSAM2 and the particle filter on
# the same constraint stream, every source plus the object landmarks and the image-to-map
# loop closures; run_study.py also runs it without those two sources.
#   hullslam run experiments/lawnmower_closures/section.yaml --out RUN
name: lawnmower_section_closures
dataset:
  scenario: ../../configs/scenarios/lawnmower_1km.yaml
  overrides: [mission.area.s_max_m=125.0, mission.area.g_min_m=6.2, mission.area.g_max_m=8.0,
              mission.start.g_m=6.2, sonar.rate_hz=2.0]
  stream: true
frontend:
  sonar_odometry: {n_f: 1}
sources: {sonar: true, wheels: true, imu: true, depth: true, hull_surface: true,
          objects: true, loop_closure: true}
backends:
  - {name: isam2}
  - {name: particle_filter, particles: 500, label: pf_500}
