# Hard cases for object detection and association (experiments/object_detection reports on
# it): three identical sea-chest gratings 8 m apart, a row of five identical anodes 1.5 m
# apart, an anode in heavy fouling, and a hole in the strip the first lane cleans, seen
# again from the opposite heading on the second lane. Two 40 m lanes of a lawn-mower on the
# port flat side. Sonar at 2 Hz (keyframe rate): ~660 frames.
name: objects_aliasing
seed: 4
hull: {length_m: 200.0, beam_m: 32.0, draft_m: 12.0, bilge_radius_m: 2.0}
world:
  butt_spacing_m: 12.0
  butt_offset_m: 0.0
  seam_spacing_m: 2.5
  bilge_keel: false
  fouling:
    areas:
      - {s_min_m: 60.0, s_max_m: 64.0, g_min_m: 3.5, g_max_m: 5.2, level: 1.0}
  objects:
    - {id: grating_1, type: sea_chest_grating, s_m: 30.0, g_m: 7.4, length_m: 1.6, width_m: 1.0}
    - {id: grating_2, type: sea_chest_grating, s_m: 38.0, g_m: 7.4, length_m: 1.6, width_m: 1.0}
    - {id: grating_3, type: sea_chest_grating, s_m: 46.0, g_m: 7.4, length_m: 1.6, width_m: 1.0}
    - {id: anode_r1, type: anode, s_m: 52.0, g_m: 7.6, length_m: 0.5, width_m: 0.15, height_m: 0.07}
    - {id: anode_r2, type: anode, s_m: 53.5, g_m: 7.6, length_m: 0.5, width_m: 0.15, height_m: 0.07}
    - {id: anode_r3, type: anode, s_m: 55.0, g_m: 7.6, length_m: 0.5, width_m: 0.15, height_m: 0.07}
    - {id: anode_r4, type: anode, s_m: 56.5, g_m: 7.6, length_m: 0.5, width_m: 0.15, height_m: 0.07}
    - {id: anode_r5, type: anode, s_m: 58.0, g_m: 7.6, length_m: 0.5, width_m: 0.15, height_m: 0.07}
    - {id: anode_fouled, type: anode, s_m: 62.0, g_m: 4.4, length_m: 0.5, width_m: 0.15, height_m: 0.07}
    - {id: hole_cleaned, type: hole, s_m: 40.0, g_m: 5.9, length_m: 0.3, width_m: 0.3}
mission:
  type: lawnmower
  start: {s_m: 26.0, g_m: 5.5, yaw_deg: 0.0}
  area: {s_min_m: 26.0, s_max_m: 66.0, g_min_m: 5.5, g_max_m: 6.4}
  lane_spacing_m: 0.9
  speed_mps: 0.25
sonar:
  rate_hz: 2.0
