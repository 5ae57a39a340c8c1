# A full cleaning mission: lawn-mower coverage (lanes along the ship, U-turns) of 60 m of the
# port side, the bilge and part of the flat bottom, about 1.1 km at 0.2 m/s (~1.5 h, ~55k
# frames). Sparse landmarks as on a real hull: weld lines and fouling almost everywhere, a
# few gratings, holes, anodes, draft marks and the end of the bilge keel. Slime on part of
# the bottom, one slip window and one encoder failure.
name: lawnmower_1km
seed: 11
hull: {length_m: 200.0, beam_m: 32.0, draft_m: 12.0, bilge_radius_m: 2.0}
world:
  butt_spacing_m: 12.0
  butt_offset_m: 6.0
  seam_spacing_m: 2.5
  bilge_keel: true
  bilge_keel_s_m: [20.0, 95.0]
  fouling:
    level: 0.5
    areas:
      - {s_min_m: 100.0, s_max_m: 125.0, g_min_m: 0.0, g_max_m: 3.0, level: 0.9}
      - {s_min_m: 140.0, s_max_m: 160.0, g_min_m: 13.0, g_max_m: 17.0, level: 0.8}
  slime_areas:
    - {s_min_m: 130.0, s_max_m: 145.0, g_min_m: 14.0, g_max_m: 16.5, robot_speed_factor: 0.7}
  objects:
    - {id: thruster_tunnel, type: hole, s_m: 94.0, g_m: 5.0, length_m: 1.8, width_m: 1.8}
    - {id: discharge_1, type: hole, s_m: 131.0, g_m: 2.2, length_m: 0.3, width_m: 0.3}
    - {id: discharge_2, type: hole, s_m: 152.0, g_m: 7.6, length_m: 0.25, width_m: 0.25}
    - {id: sea_chest_1, type: sea_chest_grating, s_m: 118.0, g_m: 11.6, length_m: 1.6, width_m: 1.0}
    - {id: sea_chest_2, type: sea_chest_grating, s_m: 146.0, g_m: 15.2, length_m: 2.2, width_m: 1.2}
    - {id: sea_chest_3, type: sea_chest_grating, s_m: 108.0, g_m: 8.3, length_m: 1.2, width_m: 0.8}
    - {id: anode_1, type: anode, s_m: 112.0, g_m: 14.5, length_m: 0.5, width_m: 0.15, height_m: 0.07}
    - {id: anode_2, type: anode, s_m: 137.0, g_m: 12.2, length_m: 0.5, width_m: 0.15, height_m: 0.07}
    - {id: anode_3, type: anode, s_m: 155.0, g_m: 16.0, length_m: 0.5, width_m: 0.15, height_m: 0.07}
    - {id: anode_4, type: anode, s_m: 125.0, g_m: 5.5, length_m: 0.5, width_m: 0.15, height_m: 0.07}
    - {id: draft_mark_4, type: depth_marking, s_m: 101.0, g_m: 4.0, length_m: 0.25, width_m: 0.1, height_m: 0.005, label: "4M"}
    - {id: draft_mark_6, type: depth_marking, s_m: 101.0, g_m: 6.0, length_m: 0.25, width_m: 0.1, height_m: 0.005, label: "6M"}
    - {id: draft_mark_8, type: depth_marking, s_m: 101.0, g_m: 8.0, length_m: 0.25, width_m: 0.1, height_m: 0.005, label: "8M"}
mission:
  type: lawnmower
  start: {s_m: 100.0, g_m: 1.0, yaw_deg: 0.0}
  area: {s_min_m: 100.0, s_max_m: 160.0, g_min_m: 1.0, g_max_m: 16.4}
  lane_spacing_m: 0.9
  speed_mps: 0.2
events:
  slip:
    - {t_start_s: 900.0, t_end_s: 960.0, robot_speed_factor: 0.4}
  encoder_failures:
    - {sensor: front, mode: stuck, t_start_s: 1500.0, t_end_s: 1800.0}
    - {sensor: left, mode: dropout, t_start_s: 2500.0, t_end_s: 2600.0}
