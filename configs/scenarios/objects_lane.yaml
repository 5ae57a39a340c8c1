# Detector test scene (experiments/object_detection reports on it; nothing is fitted here):
# a 40 m lane along the port flat side at 5.5 m depth driven towards the stern (the other
# heading than objects_train), past gratings, holes, anodes (one across the ship) and draft
# marks at other places and sizes than the training scene, then down to the bilge and back
# along the bilge keel. Sonar at 2 Hz (keyframe rate): ~600 frames.
name: objects_lane
seed: 3
hull: {length_m: 200.0, beam_m: 32.0, draft_m: 12.0, bilge_radius_m: 2.0}
world:
  butt_spacing_m: 12.0
  butt_offset_m: 2.0
  seam_spacing_m: 2.5
  bilge_keel: true
  bilge_keel_s_m: [30.0, 66.0]
  objects:
    - {id: grating_c, type: sea_chest_grating, s_m: 101.0, g_m: 5.5, length_m: 1.8, width_m: 1.1}
    - {id: grating_d, type: sea_chest_grating, s_m: 84.0, g_m: 7.3, length_m: 1.4, width_m: 0.9}
    - {id: tunnel_b, type: hole, s_m: 95.0, g_m: 3.6, length_m: 1.6, width_m: 1.6}
    - {id: discharge_c, type: hole, s_m: 90.0, g_m: 6.6, length_m: 0.3, width_m: 0.3}
    - {id: discharge_d, type: hole, s_m: 76.0, g_m: 4.8, length_m: 0.2, width_m: 0.2}
    - {id: anode_d, type: anode, s_m: 106.0, g_m: 5.5, length_m: 0.5, width_m: 0.15, height_m: 0.08}
    - {id: anode_e, type: anode, s_m: 80.0, g_m: 4.2, length_m: 0.6, width_m: 0.2, height_m: 0.1}
    - {id: anode_f, type: anode, s_m: 72.0, g_m: 6.9, length_m: 0.15, width_m: 0.5, height_m: 0.07}
    - {id: mark_c, type: depth_marking, s_m: 98.0, g_m: 4.5, length_m: 0.25, width_m: 0.1, height_m: 0.005, label: "4M"}
    - {id: mark_d, type: depth_marking, s_m: 87.0, g_m: 6.5, length_m: 0.25, width_m: 0.1, height_m: 0.005, label: "6M"}
mission:
  type: waypoints
  start: {s_m: 110.0, g_m: 5.5, yaw_deg: 180.0}
  waypoints: [[70.0, 5.5], [64.0, 9.0], [36.0, 9.0]]
  speed_mps: 0.25
sonar:
  rate_hz: 2.0
