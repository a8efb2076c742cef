"""Slow, obviously-correct references: one beam at a time, plain Python floats.

The fast tensor programs in torch_explore must match these on random inputs.
"""

from __future__ import annotations

import math

import numpy as np


def ref_traverse(px, py, cos_a, sin_a, max_range, res, origin):
    """Amanatides-Woo: the cells (row, col) a beam enters, with entry distances, in order.

    Steps in x on exact ties (tMaxX <= tMaxY), as the library documents. Stops once the next
    entry distance reaches max_range. Cells may lie outside any map.
    """
    gx = (px - origin[0]) / res
    gy = (py - origin[1]) / res
    col, row = math.floor(gx), math.floor(gy)
    step_x = (cos_a > 0) - (cos_a < 0)
    step_y = (sin_a > 0) - (sin_a < 0)
    if step_x != 0:
        first = (col + 1 - gx) if step_x > 0 else (gx - col)
        t_max_x, t_delta_x = first * res / abs(cos_a), res / abs(cos_a)
    else:
        t_max_x, t_delta_x = math.inf, math.inf
    if step_y != 0:
        first = (row + 1 - gy) if step_y > 0 else (gy - row)
        t_max_y, t_delta_y = first * res / abs(sin_a), res / abs(sin_a)
    else:
        t_max_y, t_delta_y = math.inf, math.inf
    out = [((row, col), 0.0)]
    while True:
        if t_max_x <= t_max_y:
            t, col = t_max_x, col + step_x
            t_max_x += t_delta_x
        else:
            t, row = t_max_y, row + step_y
            t_max_y += t_delta_y
        if t >= max_range:
            return out
        out.append(((row, col), t))


def ref_cast(occ: np.ndarray, pose, sensor, res, origin) -> list[float]:
    """Ranges of every beam from one pose against an `H x W` bool map."""
    h, w = occ.shape
    ranges = []
    for j in range(sensor.num_beams):
        a = 2.0 * math.pi * j / sensor.num_beams
        r = sensor.max_range
        for (row, col), t in ref_traverse(
            pose[0], pose[1], math.cos(a), math.sin(a), sensor.max_range, res, origin
        ):
            if 0 <= row < h and 0 <= col < w and occ[row, col]:
                r = t
                break
        ranges.append(min(r, sensor.max_range))
    return ranges


def ref_scan_codes(shape, pose, ranges, sensor, res, origin, eps=1e-9) -> np.ndarray:
    """Per-cell codes (0 none, 1 free, 2 occupied) of one scan, cell by cell.

    A cell entered within ``eps`` of the range counts as entered at the range: ranges from a
    ray caster are crossing distances, which this walker's accumulated ``t`` matches only to
    rounding.
    """
    h, w = shape
    free, hit = set(), set()
    for j in range(sensor.num_beams):
        a = 2.0 * math.pi * j / sensor.num_beams
        r = float(ranges[j])
        last = None
        for cell, t in ref_traverse(
            pose[0], pose[1], math.cos(a), math.sin(a), sensor.max_range, res, origin
        ):
            if t > r + eps:
                break
            if t < r - eps:
                free.add(cell)
            last = cell
        if r < sensor.max_range and last is not None:
            hit.add(last)
    codes = np.zeros((h, w), dtype=np.uint8)
    for row, col in free:
        if 0 <= row < h and 0 <= col < w:
            codes[row, col] = 1
    for row, col in hit:
        if 0 <= row < h and 0 <= col < w:
            codes[row, col] = 2
    return codes


def ref_integrate(logodds: np.ndarray, pose, ranges, sensor, res, origin) -> np.ndarray:
    """Log-odds after integrating one scan, cell by cell."""
    codes = ref_scan_codes(logodds.shape, pose, ranges, sensor, res, origin)
    out = logodds.astype(np.float64).copy()
    lo_min = math.log(sensor.clamp_min / (1 - sensor.clamp_min))
    lo_max = math.log(sensor.clamp_max / (1 - sensor.clamp_max))
    hit = math.log(sensor.prob_hit / (1 - sensor.prob_hit))
    miss = math.log(sensor.prob_miss / (1 - sensor.prob_miss))
    for (row, col), c in np.ndenumerate(codes):
        if c:
            out[row, col] = min(max(out[row, col] + (hit if c == 2 else miss), lo_min), lo_max)
    return out


def ref_entropy_bits(logodds: np.ndarray) -> float:
    """Eq. (1) in bits, cell by cell."""
    total = 0.0
    for lo in logodds.ravel():
        p = 1.0 / (1.0 + math.exp(-float(lo)))
        for q in (p, 1.0 - p):
            if q > 0:
                total -= q * math.log2(q)
    return total
