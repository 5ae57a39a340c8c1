# A tiny mission for the README: 5 m along the port flat side at 6 m depth, past an anode,
# a sea-chest grating and a weld butt. About 25 s of sonar at 10 Hz.
name: quickstart
seed: 1
hull: {length_m: 200.0, beam_m: 32.0, draft_m: 12.0, bilge_radius_m: 2.0}
world:
  butt_spacing_m: 12.0
  seam_spacing_m: 2.5
  bilge_keel: false
  objects:
    - {id: anode_q1, type: anode, s_m: 104.5, g_m: 7.2, length_m: 0.5, width_m: 0.15, height_m: 0.08}
    - {id: grating_q1, type: sea_chest_grating, s_m: 107.5, g_m: 4.6, length_m: 1.6, width_m: 1.0}
mission:
  type: straight
  start: {s_m: 100.0, g_m: 6.0, yaw_deg: 0.0}
  length_m: 5.0
  speed_mps: 0.2
