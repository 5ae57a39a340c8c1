"""Objects in sonar frames: the detector (``detector``), the association of detections to the
map (``association``) and the ``objects`` / ``loop_closure`` sources built on them
(``stage``)."""

from hullslam.frontend.objects.detector import (
    DESCRIPTOR_FIELDS,
    DETECTED_TYPES,
    Detection,
    FrameAnalysis,
    ObjectDetector,
    Region,
    region_types,
)

__all__ = ["DESCRIPTOR_FIELDS", "DETECTED_TYPES", "Detection", "FrameAnalysis",
           "ObjectDetector", "Region", "region_types"]
