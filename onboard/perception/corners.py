"""Edge-line corner refinement: a marker's corners moved to where its fitted side lines meet.

Corner detectors put the corner of a blurred convex square (any real or area-sampled image of a black
border on a white pad) a few tenths of a pixel inside the true corner, which reads as a too long
distance, and blur can pull them a few pixels off. Edges do not have that bias, so each side of the
marker is located again as a straight line (docs/perception.md, "Detection and pose", step 2).
"""

from __future__ import annotations

import cv2
import numpy as np

# The widest search either side of a side, px: enough to reach a near marker's black border from
# its pad's outline, which ArUco sometimes reports instead (it decodes the same id).
MAX_HALF_WIDTH_PX = 20.0
BORDER_CONTRAST = 8.0  # grey levels by which a side's inside must be darker than its outside
_NEXT = [1, 2, 3, 0]  # corner or side i + 1 of TL TR BR BL
_PREVIOUS = [3, 0, 1, 2]


def refine_corners_on_edges(
    grey: np.ndarray, corners: np.ndarray, cells: int, *, samples: int = 8, reach_cells=(0.8, 0.45)
) -> np.ndarray:
    """Corners (K, 4, 2) TL TR BR BL moved to the intersections of the marker's fitted side lines.

    Along each side, ``samples`` profiles across the edge locate the dark-to-bright step (going
    outward) at the gradient centroid of the strong rise nearest the current estimate; a
    total-least-squares line through those points per side, and the intersection of neighbouring
    lines, give the corners. One pass per ``reach_cells`` entry, each searching that many bit cells
    either side of the current line: within 0.8 cells the marker itself has no other dark-to-bright
    step (the next is at the inner bits, 2 cells in; the pad's outer edge is bright-to-dark). A marker
    with a side of too little contrast, or with corners that would move more than 0.75 of a bit cell
    (at least 2 px), keeps ArUco's corners. ``cells`` is the marker's width in bit cells, border
    included.
    """
    corners = np.asarray(corners, dtype=np.float64).reshape(-1, 4, 2)
    refined = corners.copy()
    grey = grey.astype(np.float32)
    cell_px = np.linalg.norm(corners[:, _NEXT] - corners, axis=2).min(axis=1) / cells
    max_shift = np.maximum(2.0, 0.75 * cell_px)
    along = np.linspace(0.2, 0.8, samples)  # stay clear of the corners themselves
    across = np.linspace(-1.0, 1.0, 17)  # profile positions, in units of the search half-width
    for reach in reach_cells:
        edge, usable = _edge_points(grey, refined, cells, reach, along, across)
        normal, offset, count = _fit_side_lines(edge, usable)
        candidate, solvable = _intersect_neighbouring_sides(normal, offset)
        ok = (
            (count >= 4).all(axis=1)
            & solvable.all(axis=1)
            & np.isfinite(candidate).all(axis=(1, 2))
            & (np.linalg.norm(candidate - corners, axis=2).max(axis=1) < max_shift)
        )
        refined = np.where(ok[:, None, None], candidate, refined)
    return refined


def dark_inside(grey: np.ndarray, corners: np.ndarray, cells: int) -> np.ndarray:
    """(K,) whether each quad (K, 4, 2) has a black border just inside its sides: the grey a quarter
    of a bit cell inside each side's middle is darker, by BORDER_CONTRAST on average, than a quarter
    cell outside it. A pad's outline left where the refinement could not reach the border fails."""
    corners = np.asarray(corners, dtype=np.float64).reshape(-1, 4, 2)
    side = corners[:, _NEXT] - corners
    length = np.linalg.norm(side, axis=2)
    outward = np.stack([side[..., 1], -side[..., 0]], axis=-1) / np.maximum(length, 1e-9)[..., None]
    step = (0.25 * length / cells)[..., None] * outward
    middle = corners + 0.5 * side
    points = np.stack([middle - step, middle + step], axis=2).astype(np.float32)  # (K, 4, 2, 2)
    flat = points.reshape(-1, 1, 2)
    values = cv2.remap(grey.astype(np.float32), flat[..., 0], flat[..., 1], cv2.INTER_LINEAR,
                       borderMode=cv2.BORDER_REPLICATE).reshape(points.shape[:3])
    return (values[..., 1] - values[..., 0]).mean(axis=1) >= BORDER_CONTRAST


def _edge_points(grey, quad, cells, reach, along, across):
    """The edge's position on each profile, (K, 4, S, 2) px, and whether it is a real edge (K, 4, S).

    Profiles run outward across side i (corner i -> i + 1) at the fractions ``along`` of its length,
    sampled at ``across`` times a half-width of ``reach`` bit cells (clipped to 0.75 px ..
    MAX_HALF_WIDTH_PX).
    """
    start, side = quad, quad[:, _NEXT] - quad
    length = np.linalg.norm(side, axis=2)
    unit = side / np.maximum(length, 1e-9)[..., None]
    # TL TR BR BL run clockwise on screen (y down), so (u_y, -u_x) points out of the marker.
    outward = np.stack([unit[..., 1], -unit[..., 0]], axis=-1)
    half = np.minimum(np.maximum(reach * length / cells, 0.75), MAX_HALF_WIDTH_PX)  # (K, 4) px, clipped
    base = start[:, :, None, :] + along[None, None, :, None] * side[:, :, None, :]  # (K, 4, S, 2)
    offsets = across[None, None, :] * half[..., None]  # (K, 4, T)
    points = base[:, :, :, None, :] + offsets[:, :, None, :, None] * outward[:, :, None, None, :]
    map_x = points[..., 0].reshape(-1, across.size).astype(np.float32)
    map_y = points[..., 1].reshape(-1, across.size).astype(np.float32)
    profile = cv2.remap(grey, map_x, map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    profile = profile.reshape(points.shape[:-1])  # (K, 4, S, T)
    shift, usable = _step_positions(profile, offsets)
    return base + shift[..., None] * outward[:, :, None, :], usable


def _step_positions(profile, offsets):
    """Each profile's dark-to-bright step: its offset along the outward normal (K, 4, S) px, and
    whether it rises by at least 8 grey levels (a real edge)."""
    rise = np.diff(profile, axis=-1)  # dark inside -> bright outside is a positive step
    peak = rise.max(axis=-1, keepdims=True)
    # Weigh only the run of rising samples around the strong step nearest the current line, so
    # the edge of a neighbouring pad or marker in the window cannot join in.
    rising = rise > 0.2 * peak
    index = np.arange(rise.shape[-1])
    nearness = np.abs(index - (rise.shape[-1] - 1) / 2.0)
    top = np.argmin(np.where(rise >= 0.5 * peak, nearness, np.inf), axis=-1)[..., None]
    run_start = np.where(~rising & (index < top), index, -1).max(axis=-1, keepdims=True)
    run_end = np.where(~rising & (index > top), index, rise.shape[-1]).min(axis=-1, keepdims=True)
    in_run = (index > run_start) & (index < run_end)
    weight = np.where(in_run, rise - 0.2 * peak, 0.0)  # less the noise floor
    mid = 0.5 * (offsets[..., 1:] + offsets[..., :-1])[:, :, None, :]
    total = weight.sum(axis=-1)
    shift = (weight * mid).sum(axis=-1) / np.maximum(total, 1e-9)  # (K, 4, S) px along outward
    usable = (peak[..., 0] > 8.0) & (total > 0)
    return shift, usable


def _fit_side_lines(edge, usable):
    """Total-least-squares line per side through its usable edge points: unit normal (K, 4, 2) and
    offset (K, 4) of the line normal . p = offset, and the number of points it went through (K, 4)."""
    w = usable.astype(np.float64)
    count = w.sum(axis=-1)
    mean = (edge * w[..., None]).sum(axis=2) / np.maximum(count, 1)[..., None]  # (K, 4, 2)
    d = (edge - mean[:, :, None, :]) * w[..., None]
    # The scatter matrix [[sxx, sxy], [sxy, syy]]'s major axis, in closed form.
    dx, dy = d[..., 0], d[..., 1]
    sxx, syy, sxy = (dx * dx).sum(axis=-1), (dy * dy).sum(axis=-1), (dx * dy).sum(axis=-1)
    angle = 0.5 * np.arctan2(2.0 * sxy, sxx - syy)  # (K, 4)
    normal = np.stack([np.sin(angle), -np.cos(angle)], axis=-1)  # the direction turned by -90 deg
    offset = (normal * mean).sum(axis=-1)
    return normal, offset, count


def _intersect_neighbouring_sides(normal, offset):
    """Corner i where side i - 1 meets side i, (K, 4, 2) px, and whether the two lines cross (K, 4)."""
    # [n_prev; n] p = [o_prev; o] by Cramer's rule.
    n_prev, o_prev = normal[:, _PREVIOUS], offset[:, _PREVIOUS]
    det = n_prev[..., 0] * normal[..., 1] - n_prev[..., 1] * normal[..., 0]
    solvable = np.abs(det) > 1e-3
    det = np.where(solvable, det, 1.0)
    corner_x = o_prev * normal[..., 1] - n_prev[..., 1] * offset
    corner_y = n_prev[..., 0] * offset - o_prev * normal[..., 0]
    return np.stack([corner_x, corner_y], axis=-1) / det[..., None], solvable
