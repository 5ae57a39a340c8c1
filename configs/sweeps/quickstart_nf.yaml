# The sonar odometry's frame step n_f (frames k and k + n_f are registered) on the quickstart
# mission, five simulated seeds each, through the quickstart comparison's four back-ends
# (iSAM2, sonar only, wheels only, dead reckoning): 15 cells, each with runs/<label>/.
#   hullslam sweep configs/sweeps/quickstart_nf.yaml --out runs/sweep_quickstart_nf --workers 2
name: quickstart_nf
base: ../experiments/quickstart_compare.yaml
grid:
  frontend.sonar_odometry.n_f: [1, 2, 3]
seeds: {range: 5}
