"""Objects in sonar frames: detection now; association and loop closure build on it."""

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
