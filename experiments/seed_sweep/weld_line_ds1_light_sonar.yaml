# configs/scenarios/weld_line_ds1.yaml (thesis dataset 1: Pioneering Spirit, port flat side at
# 9.2 m, 30.0 m weld line to weld line at 0.14 m/s) with a token sonar: this study runs the
# back-ends without sonar odometry, and the recording format always has sonar frames, so they
# are rendered small (64 x 128) and at 2 Hz instead of 256 x 512 at 10 Hz. Hull, world, mission,
# robot and the other sensors are those of weld_line_ds1.yaml.
name: weld_line_ds1_light_sonar
seed: 1
hull: {length_m: 382.0, beam_m: 124.0, draft_m: 25.0, bilge_radius_m: 3.0}
world:
  butt_spacing_m: 15.0
  butt_offset_m: 0.0
  seam_spacing_m: 3.0
  bilge_keel: false
  fouling: {level: 0.35, patch_scale_m: 2.0, contrast: 0.3}
sonar: {n_beams: 64, n_range_bins: 128, rate_hz: 2.0}
mission:
  type: straight
  start: {s_m: 150.0, g_m: 9.2, yaw_deg: 0}
  length_m: 30.0
  speed_mps: 0.14
