# Calibration scene 3 (fit only): three 4 m lanes over the port bilge of the same hull (the flat
# side ends at g = 11.5 m, the bilge arc of radius 2.5 m runs to g = 15.43 m) at g = 11.8,
# 12.7, 13.6 m, joined by U-turns, about 16 m at 0.2 m/s: the sonar sees a cylinder and the
# wheels roll on it. Seed 503.
name: calib_bilge_lawnmower
seed: 503
hull: {length_m: 250.0, beam_m: 40.0, draft_m: 14.0, bilge_radius_m: 2.5}
world:
  butt_spacing_m: 10.0
  butt_offset_m: 3.0
  seam_spacing_m: 2.8
  bilge_keel: false
  fouling: {level: 0.6, patch_scale_m: 1.5, contrast: 0.35}
mission:
  type: lawnmower
  start: {s_m: 160.0, g_m: 11.8, yaw_deg: 0.0}
  area: {s_min_m: 160.0, s_max_m: 164.0, g_min_m: 11.8, g_max_m: 13.6}
  lane_spacing_m: 0.9
  speed_mps: 0.2
