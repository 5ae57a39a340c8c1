# Thesis rotation experiment (Table 7-6): Pioneering Spirit, port flat side, a turn of
# 56.4 deg. On the vertical side the IMU yaw is gravity-referenced (drift-free ground truth).
name: turn_56deg
seed: 5
hull: {length_m: 382.0, beam_m: 124.0, draft_m: 25.0, bilge_radius_m: 3.0}
world:
  butt_spacing_m: 15.0
  seam_spacing_m: 3.0
  bilge_keel: false
  fouling: {level: 0.35, patch_scale_m: 2.0, contrast: 0.3}
mission:
  type: turn
  start: {s_m: 152.0, g_m: 12.0, yaw_deg: 0.0}
  speed_mps: 0.1
  lead_in_m: 1.5
  turn_deg: -56.4  # towards the waterline (-g)
  radius_m: 2.5
  lead_out_m: 1.5
