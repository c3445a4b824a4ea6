"""A dependency-free rasteriser of the scene (Fig. 2): table, clock hands, fingertip and scan rays, as an RGB array."""

from __future__ import annotations

import math

import numpy as np

from famula_lib.world.clock import ClockWorld

__all__ = ["render_scene"]

_TABLE = (236, 228, 212)
_BOUNDARY = (90, 90, 90)
_HANDS = ((40, 60, 140), (170, 50, 50))  # long hand blue, short hand red
_FINGERTIP = (30, 140, 60)
_RAY = (120, 180, 120)


def render_scene(world: ClockWorld, scan: np.ndarray | None = None, pixels_per_metre: float = 1000.0) -> np.ndarray:
    """Draw the world top-down, y up. ``scan`` (the distances of :meth:`ClockWorld.scan`) adds its rays.

    Returns an array of shape (H, W, 3), dtype uint8, H = W = area size x ``pixels_per_metre``.
    """
    p = world.params
    w_px, h_px = round(p.area_width * pixels_per_metre), round(p.area_height * pixels_per_metre)
    img = np.empty((h_px, w_px, 3), dtype=np.uint8)
    img[:] = _TABLE
    xs = (np.arange(w_px) + 0.5) / pixels_per_metre
    ys = (h_px - np.arange(h_px) - 0.5) / pixels_per_metre  # row 0 is the top of the table
    gx, gy = np.meshgrid(xs, ys)
    edge = p.wall_radius  # the inner face of the boundary
    img[(gx < edge) | (gx > p.area_width - edge) | (gy < edge) | (gy > p.area_height - edge)] = _BOUNDARY

    fx, fy = world.fingertip_position
    if scan is not None:
        n = len(scan)
        for k in range(n):
            a = 2 * math.pi * k / n
            length = p.fingertip_radius + float(scan[k])
            t = np.linspace(0.0, length, max(int(length * pixels_per_metre * 2), 2))
            cols = np.clip(((fx + t * math.cos(a)) * pixels_per_metre).astype(int), 0, w_px - 1)
            rows = np.clip((h_px - (fy + t * math.sin(a)) * pixels_per_metre).astype(int), 0, h_px - 1)
            img[rows, cols] = _RAY

    cx, cy = p.centre
    for hand in range(2):
        tx, ty = world.hand_tip(hand)
        dx, dy = tx - cx, ty - cy
        s = np.clip(((gx - cx) * dx + (gy - cy) * dy) / (dx * dx + dy * dy), 0.0, 1.0)
        dist = np.hypot(gx - cx - s * dx, gy - cy - s * dy)
        img[dist <= p.hand_radius] = _HANDS[hand]
    img[np.hypot(gx - fx, gy - fy) <= p.fingertip_radius] = _FINGERTIP
    img[np.hypot(gx - cx, gy - cy) <= p.hand_radius * 0.6] = (20, 20, 20)  # the pin
    return img
