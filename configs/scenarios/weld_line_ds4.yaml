# Thesis weld-line experiment, dataset 4 (Tables 7-1, 7-2): Pioneering Spirit, port flat side,
# weld line to weld line: 30.0 m with a marker weld at 15.0 m, reference depth 6.5 m, about
# 0.13 m/s (thesis: 1965-2049 frames, 225-240 s). Weld butts every 15 m put lines at the start,
# the midway marker and the end.
# At 6.5 m the fan reaches the waterline: surface reflections and wave reverberation
# (thesis Fig. 7-5).
name: weld_line_ds4
seed: 4
hull: {length_m: 382.0, beam_m: 124.0, draft_m: 25.0, bilge_radius_m: 3.0}
world:
  butt_spacing_m: 15.0
  butt_offset_m: 0.0
  seam_spacing_m: 3.0
  bilge_keel: false
  fouling: {level: 0.35, patch_scale_m: 2.0, contrast: 0.3}
mission:
  type: straight
  start: {s_m: 180.0, g_m: 6.5, yaw_deg: 180}
  length_m: 30.0
  speed_mps: 0.13
