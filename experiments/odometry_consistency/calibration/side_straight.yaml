# Calibration scene 1 (fit only; no accuracy is reported on it): a hull used nowhere else,
# 10 m along its flat port side at 6.5 m depth, 0.14 m/s. Seed 501.
name: calib_side_straight
seed: 501
hull: {length_m: 250.0, beam_m: 40.0, draft_m: 14.0, bilge_radius_m: 2.5}
world:
  butt_spacing_m: 10.0
  butt_offset_m: 3.0
  seam_spacing_m: 2.8
  bilge_keel: false
  fouling: {level: 0.45, patch_scale_m: 1.8, contrast: 0.32}
mission:
  type: straight
  start: {s_m: 120.0, g_m: 6.5, yaw_deg: 0.0}
  length_m: 10.0
  speed_mps: 0.14
