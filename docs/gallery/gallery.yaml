# Base scenario of the sonar gallery (docs/sonar_images.md): a short, slow lane on the port
# flat side of a 200 m ship, with one object of each kind placed ahead of the robot in
# separate parts of the hull. make.sh moves the robot to each case with --set.
name: gallery
seed: 2
hull: {length_m: 200.0, beam_m: 32.0, draft_m: 12.0, bilge_radius_m: 2.0}
world:
  butt_spacing_m: 12.0
  butt_offset_m: 6.0
  seam_spacing_m: 2.5
  bilge_keel: false
  objects:
    - {id: grating_g, type: sea_chest_grating, s_m: 44.0, g_m: 8.0, length_m: 1.8, width_m: 1.1}
    - {id: anode_g, type: anode, s_m: 63.5, g_m: 7.6, length_m: 0.5, width_m: 0.15, height_m: 0.08}
    - {id: tunnel_g, type: hole, s_m: 85.0, g_m: 7.0, length_m: 1.6, width_m: 1.6}
mission:
  type: straight
  start: {s_m: 20.0, g_m: 8.0, yaw_deg: 0.0}
  length_m: 0.3
  speed_mps: 0.1
