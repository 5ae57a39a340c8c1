# A 200 m section of the 1 km lawn-mower (configs/scenarios/lawnmower_1km.yaml: same hull,
# world and speed): six 30 m lanes 0.9 m apart from the flat port side (g = 8.0 m) over the
# bilge (g 10.0-13.1 m), joined by U-turns, about 190 m and 16 minutes at 0.2 m/s.
name: lawnmower_200m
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
  objects:
    - {id: sea_chest_1, type: sea_chest_grating, s_m: 118.0, g_m: 11.6, length_m: 1.6, width_m: 1.0}
    - {id: sea_chest_3, type: sea_chest_grating, s_m: 108.0, g_m: 8.3, length_m: 1.2, width_m: 0.8}
    - {id: anode_2, type: anode, s_m: 127.0, g_m: 12.2, length_m: 0.5, width_m: 0.15, height_m: 0.07}
mission:
  type: lawnmower
  start: {s_m: 100.0, g_m: 8.0, yaw_deg: 0.0}
  area: {s_min_m: 100.0, s_max_m: 130.0, g_min_m: 8.0, g_max_m: 12.5}
  lane_spacing_m: 0.9
  speed_mps: 0.2
