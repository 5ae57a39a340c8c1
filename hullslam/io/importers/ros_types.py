"""ROS message types for bags: the standard stores of ``rosbags`` plus the sonar messages that
no standard store has, bundled here because a bag does not always carry its definitions (ROS 2
bags before Iron carry none).

The sonar definitions are the public ``.msg`` files, field for field (the ROS 1 md5 sums that
``tests/test_import_rosbag.py`` checks are the ones their packages publish):

- ``marine_acoustic_msgs/ProjectedSonarImage`` (apl-ocean-engineering/marine_msgs, 2.x): the
  community's standard imaging-sonar message;
- ``sonar_oculus/OculusPing`` (the driver Bruce SLAM records: Oculus M750d/M1200d pings with
  the bearing table and a compressed polar image);
- ``tf2_msgs/TFMessage``, standard, but not in ``rosbags``' ROS 1 store.
"""

from __future__ import annotations

from functools import lru_cache

from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

_PING_INFO = """\
float32 frequency
float32 sound_speed
float32[] tx_beamwidths
float32[] rx_beamwidths
"""

_SONAR_IMAGE_DATA = """\
bool is_bigendian
uint32 DTYPE_UINT8 = 0
uint32 DTYPE_INT8 = 1
uint32 DTYPE_UINT16 = 2
uint32 DTYPE_INT16 = 3
uint32 DTYPE_UINT32 = 4
uint32 DTYPE_INT32 = 5
uint32 DTYPE_UINT64 = 6
uint32 DTYPE_INT64 = 7
uint32 DTYPE_FLOAT32 = 8
uint32 DTYPE_FLOAT64 = 9
uint32 dtype
uint32 beam_count
uint8[] data
"""

_PROJECTED_SONAR_IMAGE = """\
std_msgs/Header header
PingInfo ping_info
geometry_msgs/Vector3[] beam_directions
float32[] ranges
SonarImageData image
"""

_OCULUS_FIRE = """\
std_msgs/Header header
uint8 mode
uint8 gamma
uint8 flags
float64 range
float64 gain
float64 speed_of_sound
float64 salinity
"""

_OCULUS_PING = """\
std_msgs/Header header
OculusFire fire_msg
uint32 ping_id
uint16 part_number
uint32 start_time
int16[] bearings
float64 range_resolution
uint32 num_ranges
uint32 num_beams
sensor_msgs/CompressedImage ping
"""

# Standard, but missing from rosbags' ROS 1 store.
_TF_MESSAGE = """\
geometry_msgs/TransformStamped[] transforms
"""

BUNDLED = {
    "marine_acoustic_msgs/msg/PingInfo": _PING_INFO,
    "marine_acoustic_msgs/msg/SonarImageData": _SONAR_IMAGE_DATA,
    "marine_acoustic_msgs/msg/ProjectedSonarImage": _PROJECTED_SONAR_IMAGE,
    "sonar_oculus/msg/OculusFire": _OCULUS_FIRE,
    "sonar_oculus/msg/OculusPing": _OCULUS_PING,
    "tf2_msgs/msg/TFMessage": _TF_MESSAGE,
}

PROJECTED_SONAR_IMAGE = "marine_acoustic_msgs/msg/ProjectedSonarImage"
OCULUS_PING = "sonar_oculus/msg/OculusPing"


@lru_cache(maxsize=2)
def typestore(ros1: bool) -> Typestore:
    """ROS 1 Noetic or ROS 2 Humble standard messages plus the bundled ones it lacks."""
    store = get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.ROS2_HUMBLE)
    types = {}
    for name, text in BUNDLED.items():
        if name not in store.fielddefs:
            types.update(get_types_from_msg(text, name))
    store.register(types)
    return store
