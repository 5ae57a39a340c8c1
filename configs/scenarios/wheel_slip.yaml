# Thesis wheel-slip experiment (Table 7-7, Fig. 7-11/12): OOCL Europe, port flat side, about
# 6.5 m along the ship; from about 48 s the wheels slip on slime and the robot's motion
# stagnates while the encoders keep counting.
name: wheel_slip
seed: 7
hull: {length_m: 323.0, beam_m: 42.8, draft_m: 14.0, bilge_radius_m: 2.5}
world:
  butt_spacing_m: 12.0
  seam_spacing_m: 2.5
  bilge_keel: false
  fouling: {level: 0.7, patch_scale_m: 1.0, contrast: 0.45}
mission:
  type: straight
  start: {s_m: 160.0, g_m: 8.0, yaw_deg: 0.0}
  length_m: 6.5
  speed_mps: 0.12
events:
  slip:
    - {t_start_s: 48.0, t_end_s: 200.0, robot_speed_factor: 0.15}
