# The quickstart mission through the particle filter beside iSAM2 on the identical constraint
# stream (every source), with dead reckoning as the floor. The filter's run folder holds
# trajectory_est.tum (the weighted mean of the particles' paths), trajectory_best.tum (the path
# of the particle with the highest accumulated likelihood), landmarks.csv when there are
# landmarks, and diagnostics.csv (effective sample size, resampling, the cloud's spread, the
# NEES of its pose covariance against the truth per keyframe).
#   hullslam run configs/experiments/quickstart_pf.yaml --out runs/quickstart_pf
name: quickstart_pf
dataset: {scenario: ../scenarios/quickstart.yaml}
frontend:
  sonar_odometry: {n_f: 3}
sources: {sonar: true, wheels: true, imu: true, depth: true, hull_surface: true}
backends:
  - {name: isam2}
  - {name: particle_filter, particles: 500, label: pf_500}
  - {name: dead_reckoning}
evaluation: {alignments: [se3], nees: true}
