"""Figures: ground-truth maps, beliefs, scans (matplotlib).

Every function draws on a given ``matplotlib.axes.Axes`` and returns it, so figures compose.
World coordinates (metres) are used on both axes, with ``y`` up. No backend is chosen here:
a notebook shows the figures inline, a script without a display gets matplotlib's headless
default, and the command line (which only saves figures) uses Agg.
"""

from __future__ import annotations

import math

import matplotlib.pyplot as plt
import torch
from matplotlib.axes import Axes
from matplotlib.collections import LineCollection

from torch_explore.exceptions import InvalidShapeError
from torch_explore.planning.planner import Decision
from torch_explore.sensing.model import RangeSensor
from torch_explore.world.grid import OccupancyGrid
from torch_explore.world.maps import GridMap

__all__ = [
    "belief_legend",
    "plot_belief",
    "plot_decision",
    "plot_fov_wedges",
    "plot_map",
    "plot_path",
    "plot_replay",
    "plot_scan",
    "plot_team_trajectory",
    "plot_trajectory",
    "plt",
]


def _show(ax: Axes, image, extent: tuple[float, float, float, float], title: str) -> Axes:
    """Draw an `H x W` image in [0, 1] (row 0 at the bottom) in world coordinates."""
    ax.imshow(image, origin="lower", extent=extent, cmap="gray_r", vmin=0, vmax=1,
              interpolation="nearest")  # fmt: skip
    ax.set_title(title)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_aspect("equal")
    return ax


def plot_map(ax: Axes, gmap: GridMap, title: str | None = None) -> Axes:
    """Draw a ground-truth map: obstacles black, free space white."""
    return _show(
        ax, gmap.occupied.cpu().numpy(), gmap.extent, title if title is not None else gmap.name
    )


def plot_belief(ax: Axes, grid: OccupancyGrid, title: str = "belief") -> Axes:
    """Draw one belief grid (`H x W`): occupancy probability, unknown cells grey."""
    if grid.logodds.ndim != 2:
        raise InvalidShapeError(
            f"plot_belief draws one H x W grid, got batch shape {tuple(grid.batch_shape)} "
            "(index the batch first: grid[i])"
        )
    return _show(ax, grid.probability().detach().cpu().numpy(), grid.extent, title)


def plot_scan(
    ax: Axes,
    pose: torch.Tensor,
    ranges: torch.Tensor,
    sensor: RangeSensor,
    every: int = 4,
    color: str = "tab:orange",
) -> Axes:
    """Draw one scan: beams from ``pose`` (`2`) with ``ranges`` (`R`), every ``every``-th beam,
    end points of beams that hit something as dots."""
    d = sensor.beam_directions(torch.float64)
    p = pose.detach().cpu().double()
    r = ranges.detach().cpu().double()
    ends = p + r.unsqueeze(-1) * d
    segs = torch.stack((p.expand_as(ends), ends), dim=1)[::every].numpy()  # R' x 2 x 2
    ax.add_collection(LineCollection(segs, colors=color, linewidths=0.4, alpha=0.6))
    hit = r < sensor.max_range
    ax.scatter(ends[hit, 0], ends[hit, 1], s=2, color="tab:red", zorder=3)
    ax.scatter([p[0]], [p[1]], s=30, color="tab:blue", zorder=4, marker="o")
    return ax


def plot_fov_wedges(
    ax: Axes,
    poses,
    sensor: RangeSensor,
    every: int = 1,
    color: str = "tab:orange",
) -> Axes:
    """Draw the field of view at poses `K x 3` ``(x, y, theta)``: a wedge of the sensor's
    range and ``fov`` centred on each heading (every ``every``-th pose), and a heading tick."""
    from matplotlib.patches import Wedge

    p = torch.as_tensor(poses).detach().cpu().double()[::every]
    half = math.degrees(sensor.fov) / 2.0
    for x, y, t in p.tolist():
        deg = math.degrees(t)
        ax.add_patch(Wedge((x, y), sensor.max_range, deg - half, deg + half, color=color,
                           alpha=0.08, lw=0))  # fmt: skip
        ax.plot([x, x + 0.15 * math.cos(t)], [y, y + 0.15 * math.sin(t)], "-", color="k", lw=0.6)
    return ax


def belief_legend(ax: Axes, ground_truth: bool = False) -> Axes:
    """A colour bar for a belief's grey levels: occupancy probability, free (white) to
    occupied (black), unknown cells at 0.5 (grey); with ``ground_truth``, a map's two levels
    (free, obstacle)."""
    from matplotlib.cm import ScalarMappable
    from matplotlib.colors import Normalize
    from mpl_toolkits.axes_grid1 import make_axes_locatable

    cax = make_axes_locatable(ax).append_axes("right", size="3%", pad=0.08)
    ticks = [0.0, 1.0] if ground_truth else [0.0, 0.5, 1.0]
    bar = ax.figure.colorbar(ScalarMappable(Normalize(0, 1), "gray_r"), cax=cax, ticks=ticks)
    bar.ax.set_yticklabels(["free", "obstacle"] if ground_truth else
                           ["free", "unknown", "occupied"])  # fmt: skip
    bar.set_label("ground truth" if ground_truth else "P(occupied)")
    return ax


def plot_path(ax: Axes, path, moves=None, label: bool = True) -> Axes:
    """Draw a path `N x 2|3` (metres): its moves in red, the moves flagged in ``moves`` (a dict
    ``name -> N-1`` bools, e.g. ``{"backtrack": ...}``) dashed in their own colours, the start
    (green circle) and the end (blue square); with ``label``, each in the legend. Flagged moves
    are drawn over the others (a backtracking move retraces a forward one)."""
    p = torch.as_tensor(path).detach().cpu().double()[:, :2]
    flagged = torch.zeros(max(p.shape[0] - 1, 0), dtype=torch.bool)
    styles = {"backtrack": "tab:orange", "frontier": "tab:purple"}
    for name, flags in (moves or {}).items():
        f = torch.as_tensor(flags, dtype=torch.bool).cpu()
        if not bool(f.any()):
            continue
        flagged |= f
        segs = torch.stack((p[:-1], p[1:]), dim=1)[f].numpy()
        ax.add_collection(LineCollection(segs, colors=styles.get(name, "tab:brown"),
                                         linewidths=1.4, linestyles="--", zorder=3,
                                         label=f"{name} move" if label else None))  # fmt: skip
    segs = torch.stack((p[:-1], p[1:]), dim=1)[~flagged].numpy()
    ax.add_collection(LineCollection(segs, colors="tab:red", linewidths=1.0,
                                     label="move" if label else None))  # fmt: skip
    ax.plot(p[0, 0], p[0, 1], "o", color="tab:green", ms=7, label="start" if label else None)
    ax.plot(p[-1, 0], p[-1, 1], "s", color="tab:blue", ms=6, label="end" if label else None)
    return ax


def plot_trajectory(world: GridMap, result, title: str | None = None,
                    sensor: RangeSensor | None = None):  # fmt: skip
    """The paper's Figs. 3-4: ground truth (top) and the final belief with the path (bottom).

    Moves are red, backtracking moves dashed orange and frontier waypoints dashed purple; the
    belief has a colour bar for its grey levels. A trajectory over ``(x, y, theta)`` also gets
    each pose's heading and, with ``sensor`` given, its field-of-view wedge
    (:func:`plot_fov_wedges`; every 10th pose).

    Args:
        world: the ground truth.
        result: a :class:`~torch_explore.simulation.TrialResult`.
        title: a title for the figure.
        sensor: the sensor, to draw its field of view along a trajectory of poses.

    Returns:
        The matplotlib figure.
    """
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(7.5, 9.5))
    plot_map(top, world, f"{world.name}: ground truth")
    belief = OccupancyGrid(result.belief, world.resolution, world.origin)
    plot_belief(bottom, belief, "final belief and path")
    belief_legend(bottom)
    belief_legend(top, ground_truth=True)
    path = result.trajectory
    moves = {"backtrack": [s.backtrack for s in result.steps],
             "frontier": [s.frontier for s in result.steps]}  # fmt: skip
    plot_path(top, path, moves, label=False)
    plot_path(bottom, path, moves)
    if path.shape[1] == 3 and sensor is not None:
        plot_fov_wedges(bottom, path, sensor, every=10)
    x0, x1, y0, y1 = world.extent
    for ax in (top, bottom):
        ax.set_xlim(x0, x1)
        ax.set_ylim(y0, y1)
    bottom.legend(loc="upper right", fontsize=8)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return fig


def plot_team_trajectory(world: GridMap, result, title: str | None = None):
    """A team's trial (:class:`~torch_explore.simulation.teams.TeamResult`): the ground truth
    and the final shared belief, each robot's path in its own colour (start circle, end
    square), and the team's coverage against rounds beside them.

    Returns:
        The matplotlib figure.
    """
    fig = plt.figure(figsize=(12, 9.5))
    grid = fig.add_gridspec(2, 2, width_ratios=(2.2, 1))
    top, bottom = fig.add_subplot(grid[0, 0]), fig.add_subplot(grid[1, 0])
    curve = fig.add_subplot(grid[:, 1])
    plot_map(top, world, f"{world.name}: ground truth")
    belief_legend(top, ground_truth=True)
    belief = OccupancyGrid(result.belief, world.resolution, world.origin)
    plot_belief(bottom, belief, "final shared belief and the robots' paths")
    belief_legend(bottom)
    colours = plt.get_cmap("tab10").colors
    for j, traj in enumerate(result.trajectories):
        p = traj.detach().cpu().double()[:, :2].numpy()
        c = colours[j % len(colours)]
        for ax in (top, bottom):
            ax.plot(p[:, 0], p[:, 1], "-", color=c, lw=1.0, label=f"robot {j}")
            ax.plot(p[0, 0], p[0, 1], "o", color=c, ms=7, mec="k")
            ax.plot(p[-1, 0], p[-1, 1], "s", color=c, ms=6, mec="k")
    x0, x1, y0, y1 = world.extent
    for ax in (top, bottom):
        ax.set_xlim(x0, x1)
        ax.set_ylim(y0, y1)
    bottom.legend(loc="upper right", fontsize=8, title="circle: start, square: end",
                  title_fontsize=7)  # fmt: skip
    rounds = torch.arange(result.coverage.numel())
    curve.plot(rounds, 100 * result.coverage, color="k", lw=1.5, label="team")
    for j in range(result.robots):
        curve.plot(rounds, 100 * result.robot_coverage[:, j], color=colours[j % len(colours)],
                   lw=0.8, label=f"robot {j}'s own scans")  # fmt: skip
    curve.set_xlabel("round")
    curve.set_ylabel("observable cells seen [%]")
    curve.set_title(f"coverage (overlap {result.overlap:.2f})")
    curve.legend(fontsize=8)
    curve.grid(alpha=0.3)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return fig


def plot_replay(result, title: str | None = None):
    """A replayed recording (:class:`~torch_explore.replay.ReplayResult`): the final belief,
    the recorded path, and where the Planner would have sent the robot (an arrow from the pose
    of each decision to its target; backtracking decisions orange).

    Returns:
        The matplotlib figure.
    """
    fig, ax = plt.subplots(figsize=(8, 7))
    plot_belief(ax, result.belief, "replayed belief, recorded path and the Planner's targets")
    belief_legend(ax)
    plot_path(ax, result.poses)
    shown = result.decided & result.targets[:, 0].isfinite()
    kinds = ((~result.backtracked, "tab:cyan", "decision"),
             (result.backtracked, "tab:orange", "backtrack decision"))  # fmt: skip
    for flag, color, name in kinds:
        k = shown & flag
        if bool(k.any()):
            p, t = result.poses[k, :2], result.targets[k, :2]
            d = t - p
            ax.quiver(p[:, 0], p[:, 1], d[:, 0], d[:, 1], angles="xy", scale_units="xy",
                      scale=1.0, width=0.003, color=color, label=name)  # fmt: skip
    ax.legend(loc="upper right", fontsize=8)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return fig


def plot_decision(
    grid: OccupancyGrid,
    decision: Decision,
    variance: torch.Tensor | None = None,
    dense: torch.Tensor | None = None,
    title: str = "",
):
    """The paper's Figs. 1, 2 and 6 for one decision step, as a 2 x 2 figure, from a
    :class:`~torch_explore.Decision`.

    (a) MI at the Sobol samples over the belief; (b) the strategy's values over ``C_action``
    (for ``gp``: the GP mean, the samples keeping their computed MI); (c) a variance over
    ``C_action`` (the GP's, when given); (d) the dense exact MI of every action (when given),
    with the best sample (green star) and the decision's target (red star). Panels (a), (b)
    and (d) share one colour scale in bits, so equal colours are equal values.

    Args:
        grid: the belief the decision was made on (`H x W`).
        decision: an unbatched :class:`~torch_explore.Decision` (one robot).
        variance: `A` a variance over the decision's action space, bits^2, or None.
        dense: `A` the exact MI of every action (:func:`~torch_explore.dense_information`),
            or None.
        title: the figure's title.

    Returns:
        The matplotlib figure.

    Raises:
        InvalidShapeError: the decision is batched.
    """
    space, sample = decision.space, decision.sample
    if space.mask.ndim != 1:
        raise InvalidShapeError(
            f"plot_decision draws one robot's decision, got batch shape "
            f"{tuple(space.mask.shape[:-1])}: index the decision's tensors first"
        )
    fig, axes = plt.subplots(2, 2, figsize=(10, 8.5))
    mask = space.mask.cpu()
    pos = space.positions[..., :2].cpu()[mask]
    s_pos = sample.positions[..., :2].cpu()[sample.mask.cpu()]
    s_mi = decision.sample_mi.cpu()[sample.mask.cpu()]
    values = decision.action_values.cpu()[mask]
    shown = values.isfinite()
    x, y = (float(v) for v in space.robot[:2].tolist())
    span = space.radius + 0.6
    bits = [s_mi, values[shown]] + ([dense.cpu()[mask]] if dense is not None else [])
    bits = torch.cat([b.double() for b in bits]) if bits else torch.zeros(1)
    lo, hi = (float(bits.min()), float(bits.max())) if bits.numel() else (0.0, 1.0)
    panels = (
        (axes[0, 0], "(a) MI at the Sobol samples [bits]", s_pos, s_mi, 60, (lo, hi)),
        (axes[0, 1], "(b) the strategy's values over C_action [bits]", pos[shown],
         values[shown], 14, (lo, hi)),
        (axes[1, 0], "(c) GP variance [bits^2]", pos,
         None if variance is None else variance.cpu()[mask], 14, None),
        (axes[1, 1], "(d) exact MI of every action [bits]", pos,
         None if dense is None else dense.cpu()[mask], 14, (lo, hi)),
    )  # fmt: skip
    for ax, name, p, v, size, limits in panels:
        plot_belief(ax, grid, name)
        if v is None:
            ax.text(0.5, 0.5, "not given", transform=ax.transAxes, ha="center")
        else:
            vmin, vmax = limits if limits is not None else (None, None)
            sc = ax.scatter(p[:, 0], p[:, 1], c=v, s=size, cmap="coolwarm", marker="s",
                            vmin=vmin, vmax=vmax)  # fmt: skip
            fig.colorbar(sc, ax=ax, fraction=0.046)
        ax.plot(x, y, "o", color="tab:blue", ms=7)
        ax.set_xlim(x - span, x + span)
        ax.set_ylim(y - span, y + span)
    target = decision.target[:2].cpu()
    for ax in (axes[0, 1], axes[1, 1]):
        if s_mi.numel():
            best = s_pos[s_mi.argmax()]
            ax.plot(*best.tolist(), "*", color="tab:green", ms=16, mec="k", label="best sample")
        ax.plot(*target.tolist(), "*", color="tab:red", ms=16, mec="k", label="the decision")
    axes[1, 1].legend(loc="lower right", fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    return fig
