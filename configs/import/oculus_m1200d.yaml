# hullslam import oculus three_pings_8bit.raw --out REC --config configs/import/oculus_m1200d.yaml
# The liboculus M1200d sample (shared/data/real_fls/liboculus_m1200d, BSD-3-Clause): version-0
# SimplePingResult pings, whose start-time field has no documented unit, so the times come from
# the ping ids at rate_hz. The sample does not state its ping rate or mount: 10 Hz is the
# Oculus "normal" rate, the mount a static sonar looking down at the bottom.
rate_hz: 10.0
sonar:
  mount:
    tilt_deg: 0.0
    elevation_width_deg: 12.0   # M1200d high-frequency mode (2.1 MHz): 60 x 12 deg
    height_m: 0.5
    mount_x_m: 0.0
    mount_y_m: 0.0
