"""The star-shaped distance scan of Section II: rays from the fingertip's centre to the first hand or wall.

:func:`analytic_scan` computes it against the scene's few shapes (the area's inner faces and the two capsule-shaped
hands); :func:`pymunk_scan` asks pymunk's ray queries, the reference the analytic scan is tested against.
"""

from __future__ import annotations

import math
from functools import cache

import numpy as np

from famula_lib.checks import check_int

__all__ = ["analytic_scan", "pymunk_scan", "ray_directions"]


def analytic_scan(world, n_rays: int) -> np.ndarray:
    """Star-shaped distance scan: ``n_rays`` rays from the fingertip's centre at angles 2 pi k / n_rays.

    Each entry is the distance (m) from the fingertip's rim to the first hand or boundary along the ray, so contact
    reads 0. Shape ``(n_rays,)``, float32. Rays never see the fingertip itself and always hit the boundary.

    Computed analytically against the scene's few shapes (the boundary's inner faces and the two capsule-shaped
    hands), which is ~2x faster than pymunk's ``segment_query_first`` and agrees with it to 1e-9 m
    (:func:`pymunk_scan`, tested).
    """
    dirs = ray_directions(n_rays)
    p = world.params
    x, y = world.fingertip.position
    lo, hi_x, hi_y = p.wall_radius, p.area_width - p.wall_radius, p.area_height - p.wall_radius
    dist = []
    for c, s in dirs:  # the boundary: the first inner face the ray meets
        tx = (hi_x - x) / c if c > 1e-12 else ((lo - x) / c if c < -1e-12 else math.inf)
        ty = (hi_y - y) / s if s > 1e-12 else ((lo - y) / s if s < -1e-12 else math.inf)
        dist.append(min(ty, tx))
    r = p.hand_radius
    step = 2 * math.pi / n_rays
    for hd in world.hands:
        length = hd.length
        cx, cy = hd.body.position  # the pinned end (the pin holds it at the centre to ~1e-5 m)
        ux, uy = math.cos(hd.body.angle), math.sin(hd.body.angle)
        qx, qy = x - cx, y - cy
        along, perp = qx * ux + qy * uy, qy * ux - qx * uy  # the fingertip's centre in the hand's frame
        # only rays within the angular extent of the hand's bounding disc can hit it
        mx, my = cx + 0.5 * length * ux - x, cy + 0.5 * length * uy - y
        reach = 0.5 * length + r
        d_mid = math.hypot(mx, my)
        if d_mid <= reach:
            candidates = range(n_rays)
        else:
            phi, half = math.atan2(my, mx), math.asin(reach / d_mid)
            first, last = math.ceil((phi - half) / step), math.floor((phi + half) / step)
            candidates = [k % n_rays for k in range(first, last + 1)]
        for k in candidates:
            c, s = dirs[k]
            t = _ray_capsule(along, perp, c * ux + s * uy, s * ux - c * uy, length, r)
            dist[k] = min(dist[k], t)
    out = np.array(dist, dtype=np.float64) - p.fingertip_radius
    return np.maximum(out, 0.0).astype(np.float32)

def pymunk_scan(world, n_rays: int, shape_filter) -> np.ndarray:
    """The same scan as :func:`analytic_scan` through pymunk's ray queries (the reference the analytic scan is tested on)."""
    dirs = ray_directions(n_rays)
    p = world.params
    reach = math.hypot(p.area_width, p.area_height)
    x, y = world.fingertip.position
    out = np.empty(n_rays, dtype=np.float32)
    for k, (c, s) in enumerate(dirs):
        hit = world.space.segment_query_first((x, y), (x + reach * c, y + reach * s), 0.0, shape_filter)
        d = reach if hit is None else hit.alpha * reach
        out[k] = max(d - p.fingertip_radius, 0.0)
    return out

@cache
def _directions(n_rays: int) -> tuple[tuple[float, float], ...]:
    angles = [2 * math.pi * k / n_rays for k in range(n_rays)]
    return tuple((math.cos(a), math.sin(a)) for a in angles)


def ray_directions(n_rays: int) -> tuple[tuple[float, float], ...]:
    """Unit directions of the star: ray k at angle 2 pi k / n_rays, counter-clockwise from +x."""
    check_int(n_rays, "n_rays", 1)
    return _directions(int(n_rays))


def _ray_capsule(ox: float, oy: float, dx: float, dy: float, length: float, r: float) -> float:
    """Distance along a unit ray from (ox, oy) in direction (dx, dy) to a capsule around the segment (0,0)-(length,0)
    of radius r; 0 if the origin lies inside it, inf if the ray misses."""
    along = min(max(ox, 0.0), length)
    if (ox - along) ** 2 + oy * oy <= r * r:
        return 0.0
    if abs(oy) > r and oy * dy < 0:  # heading for a flat side
        t = (abs(oy) - r) / abs(dy)
        if 0.0 <= ox + t * dx <= length:
            return t
    best = math.inf
    for ex in (0.0, length):  # the round ends
        px = ox - ex
        b = px * dx + oy * dy
        if b >= 0:
            continue
        disc = b * b - (px * px + oy * oy - r * r)
        if disc >= 0:
            t = -b - math.sqrt(disc)
            if 0 <= t < best:
                best = t
    return best
