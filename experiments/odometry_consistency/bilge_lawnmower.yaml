# A small lawnmower piece over the port bilge of the quickstart hull (draft 12 m, bilge radius
# 2 m: the flat side ends at g = 10 m, the bilge arc runs to g = 13.14 m): three 4 m lanes at
# g = 10.3, 11.2, 12.1 m, joined by U-turns, about 15 m at 0.2 m/s. The hull curves across the
# lanes, so the sonar sees a cylinder and the wheels roll on it.
name: bilge_lawnmower
seed: 21
hull: {length_m: 200.0, beam_m: 32.0, draft_m: 12.0, bilge_radius_m: 2.0}
world:
  butt_spacing_m: 12.0
  butt_offset_m: 6.0
  seam_spacing_m: 2.5
  bilge_keel: false
  fouling: {level: 0.5, patch_scale_m: 1.5, contrast: 0.35}
mission:
  type: lawnmower
  start: {s_m: 100.0, g_m: 10.3, yaw_deg: 0.0}
  area: {s_min_m: 100.0, s_max_m: 104.0, g_min_m: 10.3, g_max_m: 12.1}
  lane_spacing_m: 0.9
  speed_mps: 0.2
