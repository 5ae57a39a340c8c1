# A bag recorded with the sonar_oculus driver (as Bruce SLAM's BlueROV bags are): pings on
# sonar_oculus/OculusPing. Name your own topics; streams your robot does not have are null.
sonar:
  topic: /sonar_oculus_node/M750d/ping
  mirror: false          # true if the sonar is mounted upside down
  mount:
    tilt_deg: 10.0
    elevation_width_deg: 20.0    # M750d low-frequency mode (750 kHz): 130 x 20 deg
    height_m: 0.3
    mount_x_m: 0.5
    mount_y_m: 0.0
imu:
  topic: null            # the bag's sensor_msgs/Imu topic, if it has exactly one
depth: null
wheels: null
groundtruth: null
