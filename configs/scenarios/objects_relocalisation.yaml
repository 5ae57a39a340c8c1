# Relocalisation scene (experiments/relocalisation): a 60 m stretch of the port flat side at
# 5.5 m depth with a row of a-priori map objects every ~4 m, a few of them alike (seven
# identical anodes, three identical gratings, four identical holes): one sighting matches
# many map objects, only their sequence tells where the robot is. The robot drives 30 m
# towards the stern from ``mission.start`` (the study moves it along the lane). Sonar at 2 Hz
# (the keyframe rate): ~240 frames.
name: objects_relocalisation
seed: 1
hull: {length_m: 200.0, beam_m: 32.0, draft_m: 12.0, bilge_radius_m: 2.0}
world:
  butt_spacing_m: 12.0
  butt_offset_m: 2.0
  seam_spacing_m: 2.5
  bilge_keel: false
  objects:
    - {id: anode_1, type: anode, s_m: 153.0, g_m: 5.0, length_m: 0.5, width_m: 0.15, height_m: 0.08}
    - {id: hole_1, type: hole, s_m: 149.0, g_m: 6.2, length_m: 0.3, width_m: 0.3}
    - {id: anode_2, type: anode, s_m: 145.0, g_m: 4.9, length_m: 0.5, width_m: 0.15, height_m: 0.08}
    - {id: grating_1, type: sea_chest_grating, s_m: 141.0, g_m: 6.6, length_m: 1.6, width_m: 1.0}
    - {id: anode_3, type: anode, s_m: 137.0, g_m: 5.0, length_m: 0.5, width_m: 0.15, height_m: 0.08}
    - {id: hole_2, type: hole, s_m: 133.5, g_m: 4.6, length_m: 0.3, width_m: 0.3}
    - {id: anode_4, type: anode, s_m: 129.0, g_m: 6.3, length_m: 0.5, width_m: 0.15, height_m: 0.08}
    - {id: grating_2, type: sea_chest_grating, s_m: 124.0, g_m: 4.5, length_m: 1.6, width_m: 1.0}
    - {id: hole_3, type: hole, s_m: 120.0, g_m: 6.1, length_m: 0.3, width_m: 0.3}
    - {id: anode_5, type: anode, s_m: 116.0, g_m: 5.0, length_m: 0.5, width_m: 0.15, height_m: 0.08}
    - {id: anode_6, type: anode, s_m: 112.0, g_m: 6.0, length_m: 0.5, width_m: 0.15, height_m: 0.08}
    - {id: hole_4, type: hole, s_m: 108.0, g_m: 4.8, length_m: 0.3, width_m: 0.3}
    - {id: grating_3, type: sea_chest_grating, s_m: 103.0, g_m: 6.5, length_m: 1.6, width_m: 1.0}
    - {id: anode_7, type: anode, s_m: 99.0, g_m: 5.0, length_m: 0.5, width_m: 0.15, height_m: 0.08}
mission:
  type: straight
  start: {s_m: 145.0, g_m: 5.5, yaw_deg: 180.0}
  length_m: 30.0
  speed_mps: 0.25
sonar:
  rate_hz: 2.0
