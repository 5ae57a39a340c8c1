# The quickstart mission through four back-ends over one dataset: the recording is simulated
# once into RUN/recording/, the sonar odometry and the other front-ends run once, and every
# back-end gets the identical constraint stream (the sources it uses). Each writes its run
# folder RUN/runs/LABEL/; RUN/report.html, comparison.md and comparison.csv compare them
# (what `hullslam compare RUN/runs/*` writes). All share the sonar keyframes.
#   hullslam run configs/experiments/quickstart_compare.yaml --out runs/quickstart_compare
name: quickstart_compare
dataset: {scenario: ../scenarios/quickstart.yaml}
frontend:
  sonar_odometry: {n_f: 3}
sources: {sonar: true, wheels: true, imu: true, depth: true, hull_surface: true}
backends:
  - {name: isam2}                                          # fuses every source
  - {name: odometry_only, source: sonar, label: sonar_only}
  - {name: odometry_only, source: wheels, label: wheels_only}
  - {name: dead_reckoning}                                 # the current system (eq. 7-1)
# Besides the defaults (ATE from the known start pose, error build-up midway and final, RPE per
# metre, heading): the SE(3)-aligned ATE (= evo_ape -a) and the error build-up at 2.5 m.
evaluation: {alignments: [se3], ebu_at_m: [2.5]}
