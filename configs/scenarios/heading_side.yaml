# Heading observability, vertical side (issue 4): a 20 min lawn-mower on the port flat side,
# 6 lanes of 40 m at 3-7.5 m depth. The IMU has no magnetometer; here the hull normal is
# horizontal, so gravity in the body frame fixes the heading (the angle of the lane against
# the vertical) and a fused yaw stays bounded. Twin of heading_bottom.yaml (same seed, robot,
# sensors and lanes, only the girth differs). The sonar runs at 0.2 Hz only to give the
# keyframe candidate times, one every 5 s (the study fuses wheels and IMU).
name: heading_side
seed: 21
hull: {length_m: 200.0, beam_m: 32.0, draft_m: 12.0, bilge_radius_m: 2.0}
world:
  butt_spacing_m: 12.0
  seam_spacing_m: 2.5
  bilge_keel: false
sonar: {rate_hz: 0.2}
mission:
  type: lawnmower
  start: {s_m: 100.0, g_m: 3.0, yaw_deg: 0.0}
  area: {s_min_m: 100.0, s_max_m: 140.0, g_min_m: 3.0, g_max_m: 7.5}
  lane_spacing_m: 0.9
  speed_mps: 0.2
