"""hullslam: sonar-based SLAM on ship hulls."""

__version__ = "0.1.0"


class HullSlamError(Exception):
    """An error the user can fix (bad config, bad recording folder, ...).

    The message names the file, field or row at fault; the command line prints it as one line
    and exits with status 1.
    """
