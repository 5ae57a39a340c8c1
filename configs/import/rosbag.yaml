# hullslam import rosbag BAG --out REC --config configs/import/rosbag.yaml
# Every key of the rosbag import YAML, at its default unless a comment says otherwise. A topic
# left null is the bag's one topic of the stream's first type; a stream set to null is skipped.
sonar:
  topic: null            # marine_acoustic_msgs/ProjectedSonarImage, sonar_oculus/OculusPing,
                         # or sensor_msgs/Image / CompressedImage with `geometry`
  geometry: null         # Image pings: a sonar.yaml (relative to this file)
  transpose: false       # Image pings: rows are beams
  flip_range: false      # Image pings: row 0 is the farthest bin
  mirror: false          # sonar mounted upside down: its left is the robot's right
  stamp: header          # header.stamp, or `bag` for the receive times
  time_offset_s: 0.0     # added to the stamps
  on_geometry_change: resample   # range/beam table changed mid-bag: resample, or refuse
  gap_factor: 1.5        # gaps > 1.5 x the median period are reported
  png_compression: 0     # frame PNGs stored (fastest); 1-9: smaller, ~3x slower to write
  mount:                 # what no ping carries (m, deg): here the simulated robot's
    tilt_deg: 10.0
    elevation_width_deg: 20.0
    height_m: 0.306
    mount_x_m: 1.141
    mount_y_m: 0.0
imu:                     # sensor_msgs/Imu
  topic: null
  stamp: header
  time_offset_s: 0.0
  rpy_deg: [0.0, 0.0, 0.0]   # IMU mounting: rotation body <- IMU (roll, pitch, yaw)
depth:                   # sensor_msgs/FluidPressure, or std_msgs/Float64 / Float32 in m
  topic: null
  stamp: header
  time_offset_s: 0.0
  water_density_kgm3: 1025.0
  air_pressure_pa: 101325.0
  gravity_mps2: 9.80665
wheels:                  # sensor_msgs/JointState (rad/s), or nav_msgs/Odometry
  topic: null
  stamp: header
  time_offset_s: 0.0
  joints: {front: front_wheel, left: left_wheel, right: right_wheel, steer: steering}
  wheel_radius_m: null    # null: robot.yaml of a hullslam export, else the defaults
  arm_m: null             # (0.1, 0.8, 0.9 m: `hullslam config dump robot`)
  track_m: null
groundtruth:             # geometry_msgs/PoseStamped or nav_msgs/Odometry
  topic: null
  stamp: header
  time_offset_s: 0.0
  xyz_m: [0.0, 0.0, 0.0]     # the poses' frame in the plate frame
  rpy_deg: [0.0, 0.0, 0.0]
