"""Geometry helpers: rotations, poses and the sonar's polar/Cartesian image geometry."""
