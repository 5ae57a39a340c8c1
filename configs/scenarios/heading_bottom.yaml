# Heading observability, flat bottom (issue 4): the lanes of heading_side.yaml (same seed,
# robot, sensors, 6 lanes of 40 m) on the flat bottom, girth 20-24.5 m (12 m depth, 7-11 m
# from the bilge). The hull normal is vertical here, so gravity in the body frame says nothing
# about the heading: without a magnetometer the fused yaw drifts with the gyro bias. The
# sonar runs at 0.2 Hz only to give the keyframe candidate times, one every 5 s (the study
# fuses wheels and IMU).
name: heading_bottom
seed: 21
hull: {length_m: 200.0, beam_m: 32.0, draft_m: 12.0, bilge_radius_m: 2.0}
world:
  butt_spacing_m: 12.0
  seam_spacing_m: 2.5
  bilge_keel: false
sonar: {rate_hz: 0.2}
mission:
  type: lawnmower
  start: {s_m: 100.0, g_m: 20.0, yaw_deg: 0.0}
  area: {s_min_m: 100.0, s_max_m: 140.0, g_min_m: 20.0, g_max_m: 24.5}
  lane_spacing_m: 0.9
  speed_mps: 0.2
