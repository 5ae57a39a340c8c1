# Loop-closure revisit scene (experiments/loop_closure): a lawn-mower of four 20 m lanes,
# 0.9 m apart, on the port flat side, past gratings, holes and anodes, so lanes 1 and 3 (and
# 2 and 4) see the same objects from the same heading about 160 s apart and neighbouring
# lanes from the opposite heading. Sonar at 2 Hz (keyframe rate): ~700 frames.
name: objects_revisit
seed: 21
hull: {length_m: 200.0, beam_m: 32.0, draft_m: 12.0, bilge_radius_m: 2.0}
world:
  butt_spacing_m: 12.0
  butt_offset_m: 6.0
  seam_spacing_m: 2.5
  bilge_keel: false
  objects:
    - {id: grating_r1, type: sea_chest_grating, s_m: 74.0, g_m: 4.2, length_m: 1.6, width_m: 1.0}
    - {id: grating_r2, type: sea_chest_grating, s_m: 83.0, g_m: 9.4, length_m: 1.4, width_m: 0.9}
    - {id: hole_r1, type: hole, s_m: 77.0, g_m: 8.8, length_m: 0.3, width_m: 0.3}
    - {id: hole_r2, type: hole, s_m: 86.5, g_m: 4.0, length_m: 0.25, width_m: 0.25}
    - {id: tunnel_r, type: hole, s_m: 89.0, g_m: 9.6, length_m: 1.2, width_m: 1.2}
    - {id: anode_r1, type: anode, s_m: 80.0, g_m: 4.1, length_m: 0.5, width_m: 0.15, height_m: 0.08}
    - {id: anode_r2, type: anode, s_m: 79.0, g_m: 9.3, length_m: 0.6, width_m: 0.2, height_m: 0.08}
mission:
  type: lawnmower
  start: {s_m: 70.0, g_m: 5.5, yaw_deg: 0.0}
  area: {s_min_m: 70.0, s_max_m: 90.0, g_min_m: 5.5, g_max_m: 8.2}
  lane_spacing_m: 0.9
  speed_mps: 0.25
sonar:
  rate_hz: 2.0
