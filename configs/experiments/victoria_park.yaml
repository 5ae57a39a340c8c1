# Victoria Park (gtsam's victoria_park.txt: 6969 poses, odometry and 3640 sightings of 151
# trees) through the particle filter, keyframe k = pose k, compared with gtsam's batch
# optimisation of the same constraints (RUN/batch/). Known association (the file's ids) and
# the filter's own maximum-likelihood association against those ids (precision, recall).
#   hullslam run configs/experiments/victoria_park.yaml --out runs/victoria_park
# iSAM2 is not in the list: its hull landmarks (3-D points) are unconstrained in z on this
# planar file, and 31 of its updates fail (each keyframe kept by a weak prior; 9 m from the
# batch optimum, 11 min): experiments/victoria_park/RESULTS.md. Study and numbers there.
name: victoria_park
seed: 0
dataset: {gtsam: victoria_park.txt}
backends:
  - {name: particle_filter, particles: 500, label: pf_500_known}
  - {name: particle_filter, particles: 500, data_association: maximum_likelihood,
     label: pf_500_hidden_ids}
