"""Plate frame <-> ship frame: the plate is the unrolled hull chart (x = s, y = g) with the
height above the hull as z; the ship frame is the world when the hull is known."""

from __future__ import annotations

import numpy as np

from hullslam.geometry import se3
from hullslam.hull.surface import Hull
from hullslam.io.recording import HullFile
from hullslam.trajectory import Trajectory, planar_quat


def plate_to_ship(hull_file: HullFile, hull: Hull, traj: Trajectory) -> np.ndarray:
    """Ship-frame poses wTb (N, 4, 4) of plate-frame poses (z = height above the hull)."""
    s, g = hull_file.plate_to_chart(traj.position[:, 0], traj.position[:, 1])
    sRb, p = hull.pose(s, g, traj.yaw + np.deg2rad(hull_file.plate_origin.yaw_deg))
    return se3.pose(sRb, p + traj.position[:, 2:3] * hull.normal(s, g))


def ship_to_plate(hull_file: HullFile, hull: Hull, t: np.ndarray, wTb: np.ndarray
                  ) -> Trajectory:
    """Plate-frame poses of ship-frame poses: chart (s, g) of the body origin, z = its height
    above the hull, yaw = the body x axis projected on the local hull frame (e_s, e_g)."""
    s, g, height = hull.chart(wTb[:, :3, 3])
    F = hull.frame(s, g)
    x_b = wTb[:, :3, 0]
    yaw_chart = np.arctan2(np.einsum("ni,ni->n", F[..., 1], x_b),
                           np.einsum("ni,ni->n", F[..., 0], x_b))
    a = np.deg2rad(hull_file.plate_origin.yaw_deg)
    ds, dg = s - hull_file.plate_origin.s_m, g - hull_file.plate_origin.g_m
    position = np.column_stack([np.cos(a) * ds + np.sin(a) * dg,
                                -np.sin(a) * ds + np.cos(a) * dg, height])
    return Trajectory(np.asarray(t, dtype=float), position, planar_quat(yaw_chart - a), "plate")
