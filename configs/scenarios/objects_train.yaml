# Detector training scene (experiments/object_detection fits its thresholds and covariances
# here; its results are reported on other scenes). A 40 m lane along the port flat side at
# 6 m depth past one or two of every object type at several lateral offsets, then down to
# the bilge and along the bilge keel. Sonar at 2 Hz (keyframe rate): ~600 frames.
name: objects_train
seed: 1
hull: {length_m: 200.0, beam_m: 32.0, draft_m: 12.0, bilge_radius_m: 2.0}
world:
  butt_spacing_m: 12.0
  butt_offset_m: 4.0
  seam_spacing_m: 2.5
  bilge_keel: true
  bilge_keel_s_m: [68.0, 110.0]
  objects:
    - {id: grating_a, type: sea_chest_grating, s_m: 27.0, g_m: 6.0, length_m: 1.6, width_m: 1.0}
    - {id: grating_b, type: sea_chest_grating, s_m: 45.0, g_m: 3.8, length_m: 1.2, width_m: 0.8}
    - {id: tunnel_a, type: hole, s_m: 36.0, g_m: 8.2, length_m: 1.8, width_m: 1.8}
    - {id: discharge_a, type: hole, s_m: 31.0, g_m: 4.6, length_m: 0.3, width_m: 0.3}
    - {id: discharge_b, type: hole, s_m: 52.0, g_m: 6.4, length_m: 0.25, width_m: 0.25}
    - {id: anode_a, type: anode, s_m: 40.0, g_m: 6.0, length_m: 0.5, width_m: 0.15, height_m: 0.07}
    - {id: anode_b, type: anode, s_m: 48.0, g_m: 7.4, length_m: 0.5, width_m: 0.15, height_m: 0.08}
    - {id: anode_c, type: anode, s_m: 56.0, g_m: 5.0, length_m: 0.15, width_m: 0.5, height_m: 0.07}
    - {id: mark_a, type: depth_marking, s_m: 34.0, g_m: 5.0, length_m: 0.25, width_m: 0.1, height_m: 0.005, label: "5M"}
    - {id: mark_b, type: depth_marking, s_m: 58.0, g_m: 7.0, length_m: 0.25, width_m: 0.1, height_m: 0.005, label: "7M"}
mission:
  type: waypoints
  start: {s_m: 20.0, g_m: 6.0, yaw_deg: 0.0}
  waypoints: [[60.0, 6.0], [66.0, 8.8], [95.0, 8.8]]
  speed_mps: 0.25
sonar:
  rate_hz: 2.0
