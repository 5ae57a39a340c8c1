"""Reading and writing recording folders (the one on-disk format for sensor data)."""

from hullslam.io.recording import Recording, RecordingWriter, open_recording

__all__ = ["Recording", "RecordingWriter", "open_recording"]
