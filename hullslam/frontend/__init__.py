"""Front-ends: turn measurements into constraints (sonar registration and odometry, ...).

Front-ends never import gtsam and never plot; they return frozen dataclasses.
"""
