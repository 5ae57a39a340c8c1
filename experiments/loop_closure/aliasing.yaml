# Loop closures on the aliasing scene (identical gratings, a row of identical anodes, fouling
# over an anode, a hole seen again from the opposite heading): iSAM2 with every source plus
# the object landmarks and the image-to-map loop closures.
#   hullslam run experiments/loop_closure/aliasing.yaml --out RUN
name: loop_closure_aliasing
dataset: {scenario: ../../configs/scenarios/objects_aliasing.yaml, stream: true}
frontend:
  sonar_odometry: {n_f: 1}
sources: {sonar: true, wheels: true, imu: true, depth: true, hull_surface: true,
          objects: true, loop_closure: true}
backend: {name: isam2}
