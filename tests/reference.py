"""Slow, obviously-correct references: one beam at a time, plain Python floats.

The fast tensor programs in torch_explore must match these on random inputs.
"""

from __future__ import annotations

import math

import numpy as np
import torch

from torch_explore.sensing.model import RangeSensor, turned
from torch_explore.sensing.stencils import StencilTries, beam_order, stencil


def ref_traverse(px, py, cos_a, sin_a, max_range, res, origin):
    """Amanatides-Woo: the cells (row, col) a beam enters, with entry distances, in order.

    At an exact corner (tMaxX == tMaxY) it steps diagonally, as the library documents. Stops
    once the next entry distance reaches max_range. Cells may lie outside any map.
    """
    gx = (px - origin[0]) * (1.0 / res)  # the library's rounding (see _geometry)
    gy = (py - origin[1]) * (1.0 / res)
    col, row = math.floor(gx), math.floor(gy)
    fx, fy = gx - col, gy - row
    if abs(fx - 0.5) <= 1e-3 and abs(fy - 0.5) <= 1e-3:
        fx = fy = 0.5  # the library evaluates cell-centred poses at the exact centre
    step_x = (cos_a > 0) - (cos_a < 0)
    step_y = (sin_a > 0) - (sin_a < 0)
    # the next crossing along an axis is at (first + n) * delta after n crossings; computed in
    # closed form (rather than accumulated) so exact corner ties compare the same numbers
    first_x = (1.0 - fx) if step_x > 0 else fx
    first_y = (1.0 - fy) if step_y > 0 else fy
    delta_x = res / abs(cos_a) if step_x else math.inf
    delta_y = res / abs(sin_a) if step_y else math.inf
    nx = ny = 0
    out = [((row, col), 0.0)]
    while True:
        t_max_x = (first_x + nx) * delta_x if step_x else math.inf
        t_max_y = (first_y + ny) * delta_y if step_y else math.inf
        if t_max_x == t_max_y:  # an exact corner: straight into the diagonal cell
            t, col, nx, row, ny = t_max_x, col + step_x, nx + 1, row + step_y, ny + 1
        elif t_max_x < t_max_y:
            t, col, nx = t_max_x, col + step_x, nx + 1
        else:
            t, row, ny = t_max_y, row + step_y, ny + 1
        if t >= max_range:
            return out
        out.append(((row, col), t))


def beam_dirs(sensor, pose=(0.0, 0.0)) -> list[tuple[float, float]]:
    """The beam directions of a sensor at a pose ``(x, y)`` (heading 0) or ``(x, y, theta)``,
    as Python floats: at heading 0 with a full circle the library's own cos/sin values (built
    by exact reflections); otherwise the documented angles ``2 pi j / R`` (full circle) or
    ``-fov/2 + fov (j + 1/2) / R``, plus the heading, through math.cos / math.sin here."""
    heading = float(pose[2]) if len(pose) > 2 else 0.0
    n, fov = sensor.num_beams, sensor.fov
    if fov >= 2.0 * math.pi and heading == 0.0:
        return [tuple(d) for d in sensor.beam_directions(torch.float64).tolist()]
    if fov >= 2.0 * math.pi:
        angles = [2.0 * math.pi / n * j for j in range(n)]
    else:
        angles = [-fov / 2.0 + fov * (j + 0.5) / n for j in range(n)]
    return [(math.cos(a + heading), math.sin(a + heading)) for a in angles]


def ref_cast(occ: np.ndarray, pose, sensor, res, origin) -> list[float]:
    """Ranges of every beam from one pose against an `H x W` bool map."""
    h, w = occ.shape
    ranges = []
    for ca, sa in beam_dirs(sensor, pose):
        r = sensor.max_range
        for (row, col), t in ref_traverse(pose[0], pose[1], ca, sa, sensor.max_range, res, origin):
            if 0 <= row < h and 0 <= col < w and occ[row, col]:
                r = t
                break
        ranges.append(min(r, sensor.max_range))
    return ranges


def ref_scan_codes(shape, pose, ranges, sensor, res, origin, skip=()) -> np.ndarray:
    """Per-cell codes (0 none, 1 free, 2 occupied) of one scan, cell by cell.

    Cells entered before the range are free; the last cell entered at or before it (the one
    containing the end point) is occupied unless the range is ``max_range``. Beams in
    ``skip`` observe nothing.
    """
    h, w = shape
    free, hit = set(), set()
    for j, (ca, sa) in enumerate(beam_dirs(sensor, pose)):
        if j in skip:
            continue
        r = float(ranges[j])
        last = None
        for cell, t in ref_traverse(pose[0], pose[1], ca, sa, sensor.max_range, res, origin):
            if t > r:
                break
            if t < r:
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


def ref_integrate(logodds: np.ndarray, pose, ranges, sensor, res, origin, skip=()) -> np.ndarray:
    """Log-odds after integrating one scan, cell by cell (beams in ``skip`` observe nothing)."""
    codes = ref_scan_codes(logodds.shape, pose, ranges, sensor, res, origin, skip)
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


def _logit(p):
    return math.log(p / (1.0 - p))


def _h_bits(lo: float) -> float:
    p = 1.0 / (1.0 + math.exp(-lo))
    return -sum(q * math.log2(q) for q in (p, 1.0 - p) if q > 0)


def _gains(lo: float, sensor) -> tuple[float, float]:
    """(entropy drop if observed free, if observed occupied) of one cell, clamped."""
    lo_min, lo_max = _logit(sensor.clamp_min), _logit(sensor.clamp_max)
    h0 = _h_bits(lo)
    free = h0 - _h_bits(min(max(lo + _logit(sensor.prob_miss), lo_min), lo_max))
    occ = h0 - _h_bits(min(max(lo + _logit(sensor.prob_hit), lo_min), lo_max))
    return free, occ


def ref_mi_deterministic(logodds: np.ndarray, pose, sensor, res, origin) -> float:
    """Algorithm 2, beam by beam: cast in the belief, integrate into a copy, entropy drop."""
    thr = -math.inf if sensor.occupied_threshold == 0 else _logit(sensor.occupied_threshold)
    blocked = logodds > thr
    ranges = ref_cast(blocked, pose, sensor, res, origin)
    after = ref_integrate(logodds, pose, ranges, sensor, res, origin)
    return ref_entropy_bits(logodds) - ref_entropy_bits(after)


def ref_beam_expected(lo_cells: list[float], sensor) -> float:
    """Expected entropy drop of one beam over cells in order (loop over outcomes)."""
    o = [1.0 / (1.0 + math.exp(-lo)) for lo in lo_cells]
    gains = [_gains(lo, sensor) for lo in lo_cells]
    total, survive = 0.0, 1.0
    for k in range(len(o)):
        c = gains[k][1] + sum(gains[i][0] for i in range(k))
        total += o[k] * survive * c
        survive *= 1.0 - o[k]
    return total + survive * sum(g[0] for g in gains)


def ref_mi_expected(logodds: np.ndarray, pose, sensor, res, origin) -> float:
    """The expected model, beam by beam: cells after the sensor's own, inside the map."""
    h, w = logodds.shape
    total = 0.0
    for ca, sa in beam_dirs(sensor, pose):
        cells = ref_traverse(pose[0], pose[1], ca, sa, sensor.max_range, res, origin)[1:]
        lo = [float(logodds[r, c]) for (r, c), _ in cells if 0 <= r < h and 0 <= c < w]
        total += ref_beam_expected(lo, sensor)
    return total


def enumerate_beam_expected(lo_cells: list[float], sensor) -> float:
    """Exact enumeration over all 2^n occupancy configurations of a beam's cells."""
    import itertools

    o = [1.0 / (1.0 + math.exp(-lo)) for lo in lo_cells]
    gains = [_gains(lo, sensor) for lo in lo_cells]
    total = 0.0
    for config in itertools.product((False, True), repeat=len(o)):
        prob = math.prod(oi if c else 1.0 - oi for oi, c in zip(o, config, strict=True))
        first = next((i for i, c in enumerate(config) if c), None)
        stop = len(o) if first is None else first
        drop = sum(gains[i][0] for i in range(stop))
        if first is not None:
            drop += gains[first][1]
        total += prob * drop
    return total


def ref_stencil_tries(
    sensor: RangeSensor, resolution: float, dtype: torch.dtype, headings: tuple[float, ...]
) -> StencilTries:
    """The StencilTries of all ``headings`` built in one pass: the construction before the
    per-heading parts were cached and assembled (the reference they must equal)."""
    rows, cols, parents, beams, node_start, halves = [], [], [], [], [0], []
    cell_rows, cell_cols, cell_start = [], [], [0]
    # per heading, per word of beams: the entries (cell, the word's bits through it)
    entries: list[list[list[tuple[int, int]]]] = []
    for h in headings:
        st = stencil(turned(sensor, h), resolution, dtype, torch.device("cpu"))
        halves.append(st.half)
        ww = st.width
        index: dict[tuple[tuple[int, int], ...], int] = {}  # prefix -> node, first seen
        count: list[int] = []
        paths = [tuple((int(v) // ww - st.half, int(v) % ww - st.half) for v in beam
                       if v < ww * ww) for beam in st.beams.numpy()]  # fmt: skip
        through: dict[tuple[int, int], int] = {}  # cell -> the beams through it, as bits
        for r, path in enumerate(paths):
            for cell in path:
                through[cell] = through.get(cell, 0) | (1 << r)
        per_word: list[list[tuple[int, int]]] = [[] for _ in range(-(-len(paths) // 64))]
        for cell in beam_order(paths):
            bits = through[cell]
            for k, entry in enumerate(per_word):
                if (bits >> (64 * k)) & (2**64 - 1):
                    entry.append((len(cell_rows), (bits >> (64 * k)) & (2**64 - 1)))
            cell_rows.append(cell[0])
            cell_cols.append(cell[1])
        cell_start.append(len(cell_rows))
        entries.append(per_word)
        for path in paths:
            for d in range(1, len(path) + 1):
                node = index.setdefault(path[:d], len(index))
                if node == len(count):
                    count.append(0)
                count[node] += 1
        order = sorted(index, key=len)  # by depth (stable: first seen first)
        slot = {prefix: node_start[-1] + i for i, prefix in enumerate(order)}
        for prefix in order:
            rows.append(prefix[-1][0])
            cols.append(prefix[-1][1])
            parents.append(slot[prefix[:-1]] if len(prefix) > 1 else -1)
            beams.append(count[index[prefix]])
        node_start.append(len(rows))
    flat: list[tuple[int, int]] = []
    resets: list[int] = []
    word_start, extra_start = [0], [0]
    of_cell: list[list[int]] = [[] for _ in cell_rows]  # each cell's entries
    extra: list[tuple[int, int]] = []
    for per_word in entries:
        first = len(flat)
        for entry in per_word:
            resets.extend([2**64 - 1] + [0] * (len(entry) - 1) if entry else [])
            flat.extend(entry)
        for e in range(first, len(flat)):
            of_cell[flat[e][0]].append(e)
        word_start.append(len(flat))
    for g in range(len(headings)):
        for c in range(cell_start[g], cell_start[g + 1]):
            extra.extend((c, e) for e in of_cell[c][1:-1])
        extra_start.append(len(extra))
    half = max(halves)
    ww = 2 * half + 1
    window = [(cell_rows[c] + half) * ww + cell_cols[c] + half for c, _ in flat]
    parent = np.array(parents, dtype=np.int64)
    parent[parent < 0] = len(parent)
    return StencilTries(
        node_row=np.array(rows, dtype=np.int32),
        node_col=np.array(cols, dtype=np.int32),
        node_parent=parent,
        node_beams=np.array(beams, dtype=np.float64),
        node_start=np.array(node_start, dtype=np.int64),
        half=half,
        cell_row=np.array(cell_rows, dtype=np.int32),
        cell_col=np.array(cell_cols, dtype=np.int32),
        cell_start=np.array(cell_start, dtype=np.int64),
        word_cell=np.array([c for c, _ in flat], dtype=np.int32),
        word_mask=np.array([m for _, m in flat], dtype=np.uint64),
        word_reset=np.array(resets, dtype=np.uint64),
        word_start=np.array(word_start, dtype=np.int64),
        cell_pair=np.array([(e[0], e[-1]) for e in of_cell], dtype=np.int32).reshape(-1, 2),
        extra_cell=np.array([c for c, _ in extra], dtype=np.int32),
        extra_entry=np.array([e for _, e in extra], dtype=np.int32),
        extra_start=np.array(extra_start, dtype=np.int64),
        word_window=np.array(window, dtype=np.int32),
    )
