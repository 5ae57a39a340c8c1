# hullslam import images FOLDER --out REC --config configs/import/images.yaml
# FOLDER holds times.csv (file,t), sonar.yaml (the geometry and mount) and the polar images.
times: times.csv
geometry: sonar.yaml
transpose: false         # the images' rows are beams
flip_range: false        # row 0 is the farthest range bin
sonar:
  mirror: false          # column 0 is the rightmost beam
  time_offset_s: 0.0
  gap_factor: 1.5
