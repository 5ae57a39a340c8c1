# Calibration scene 2 (fit only): the same hull as side_straight.yaml, a 45 deg turn down the
# flat side (radius 3 m, 1.5 m lead-in and lead-out) at 0.1 m/s from 9 m depth. Seed 502.
name: calib_side_turn
seed: 502
hull: {length_m: 250.0, beam_m: 40.0, draft_m: 14.0, bilge_radius_m: 2.5}
world:
  butt_spacing_m: 10.0
  butt_offset_m: 3.0
  seam_spacing_m: 2.8
  bilge_keel: false
  fouling: {level: 0.55, patch_scale_m: 1.2, contrast: 0.38}
mission:
  type: turn
  start: {s_m: 140.0, g_m: 7.0, yaw_deg: 0.0}
  speed_mps: 0.1
  lead_in_m: 1.5
  turn_deg: 45.0  # towards +g, down the side
  radius_m: 3.0
  lead_out_m: 1.5
