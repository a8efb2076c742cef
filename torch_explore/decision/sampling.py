"""Sobol sampling of the action space.

Sobol sampling (``torch.quasirandom.SobolEngine``, scrambled, seeded) draws ``n`` points in
the unit square, maps them onto the action disc by the area-preserving polar map
``r = radius sqrt(u), theta = 2 pi v``, and snaps them, in draw order, each to the nearest
valid action not yet taken: ``n`` distinct actions. When fewer than ``n`` valid actions exist,
all of them are returned and the result says so (``exhausted``). The engine's points are
computed for all seeds at once, bit for bit as one engine per seed (its MT19937 bits
reproduced by a fused kernel where that kernel draws torch's bits).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence

import numpy as np
import torch

from torch_explore._caching import tensor_cache
from torch_explore._checks import (
    check_positive_int,
    check_seed,
)
from torch_explore.decision.space import ActionSample, ActionSpace
from torch_explore.exceptions import InvalidValueError
from torch_explore.fused.sampling import (
    sample_nearest,
    sobol_draw,
    sobol_points,
    sobol_polar,
    sobol_random_bits,
)

__all__ = [
    "polar_sobol_points",
    "sample_actions",
]


_SOBOL_BITS = torch.quasirandom.SobolEngine.MAXBIT


@tensor_cache(maxsize=1)
def _sobol_direction_bits() -> torch.Tensor:
    """`2 x J x J` float bits ``[d, j, J-1-k]`` (reversed) of the 2-D Sobol direction numbers."""
    state = torch.zeros(2, _SOBOL_BITS, dtype=torch.long)
    torch._sobol_engine_initialize_state_(state, 2)
    return ((state.unsqueeze(-1) >> torch.arange(_SOBOL_BITS)) & 1).flip(-1).float()


def _sobol_points(n: int, seeds: Sequence[int], dtype: torch.dtype) -> torch.Tensor:
    """`len(seeds) x n x 2` scrambled Sobol points: ``SobolEngine(2, True, seed).draw(n)``.

    Bit-identical to one ``torch.quasirandom.SobolEngine`` per seed (tested), computed for all
    seeds at once: each seed's random bits are drawn as the engine draws them (its shift, then
    its lower-triangular scrambling matrices, from a generator seeded with it), and the points
    (the shift XOR the scrambled direction numbers at the set bits of gray(i)) are one batched
    product of bit counts, reduced mod 2 (on the fused path one kernel draws the bits, by
    its MT19937 checked once against torch's generator, and the points; where that check
    fails, the points only). The engine scrambles all 30 direction
    numbers of each dimension (~40 us a seed); only the combinations the ``n`` points use are
    formed here.
    Constructing 64 engines took ~9 ms per decision step.
    """
    b, nbit = len(seeds), _SOBOL_BITS
    gray_bits, weights = _sobol_tables(n)  # 2 x n x J, J
    single = torch.get_default_dtype() == torch.float32
    points = sobol_draw(seeds, gray_bits, single, dtype, _kernel_draws_like_torch)
    if points is not None:  # the bits and the points in one kernel
        return points
    shift_bits = torch.empty(b, 2, 1, nbit, dtype=torch.float32)  # (any default dtype)
    ltm = torch.empty(b, 2, nbit, nbit, dtype=torch.float32)
    g = torch.Generator()
    for i, s in enumerate(seeds):
        g.manual_seed(int(s))
        torch.randint(2, (2, 1, nbit), generator=g, out=shift_bits[i])
        torch.randint(2, (2, nbit, nbit), generator=g, out=ltm[i])
    if single or torch.get_default_dtype() == torch.float64:  # the same bits at once
        points = sobol_points(shift_bits, ltm, gray_bits, single, dtype)
        if points is not None:
            return points
    ltm = ltm.tril_()
    ltm.diagonal(0, -2, -1).fill_(1)
    # bit J-1-p of point i is the parity of: row p of the scrambling matrix against the XOR
    # (sum mod 2) of the direction numbers at the set bits of gray(i), plus the shift's bit
    # J-1-p; parity commutes with the products, so one product of integer counts does it
    x = torch.matmul(gray_bits, ltm.transpose(-1, -2))  # B x 2 x n x J, small integers
    x.add_(shift_bits.flip(-1)).remainder_(2)
    points = torch.matmul(x.double(), weights).transpose(1, 2)  # B x n x 2, exact
    # the engine's first point (the shift) goes through the default dtype (float32)
    points[:, 0] = points[:, 0].to(torch.get_default_dtype()).double()
    return points.to(dtype)


def polar_sobol_points(
    n: int, seeds: Sequence[int], dtype: torch.dtype, radius: float
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """`len(seeds) x n` each (contiguous): the Sobol points of :func:`_sobol_points` mapped
    onto the disc of ``radius`` as :func:`sample_actions` maps them, ``r = radius *
    sqrt(u0)`` and the cosine and sine of ``theta = 2 pi u1``, the values of those torch
    expressions on the points bit for bit. On the fused path one kernel draws the points in
    planes with ``theta`` formed (the product torch forms); the square root and the cosines
    stay torch's, on contiguous planes (the strided slices of the points cost ~30 us)."""
    gray_bits, _ = _sobol_tables(n)
    single = torch.get_default_dtype() == torch.float32
    planes = sobol_polar(seeds, gray_bits, single, dtype, _kernel_draws_like_torch)
    if planes is not None:
        theta = planes[1]
        return planes[0].sqrt().mul_(radius), theta.cos(), theta.sin()
    u = _sobol_points(n, seeds, dtype)
    theta = 2.0 * math.pi * u[..., 1]
    return radius * u[..., 0].sqrt(), theta.cos(), theta.sin()


@functools.cache
def _kernel_draws_like_torch() -> bool:
    """Whether the fused kernel's MT19937 draws the bits torch's CPU generator draws (checked
    once per process on a few seeds, low and above 2^32): where a torch release changed its
    generator, the Sobol samples keep torch's bits."""
    seeds = [0, 1, 123456789, 2**32 + 7, 2**62 + 3]
    bits = sobol_random_bits(seeds, _SOBOL_BITS)
    if bits is None:
        return False
    shift, ltm = bits
    g = torch.Generator()
    for i, s in enumerate(seeds):
        g.manual_seed(s)
        want = torch.randint(2, (2 + 2 * _SOBOL_BITS, _SOBOL_BITS), generator=g).float()
        got = np.concatenate((shift[i].reshape(2, _SOBOL_BITS), ltm[i].reshape(-1, _SOBOL_BITS)))
        if not np.array_equal(got, want.numpy()):
            return False
    return True


@tensor_cache(maxsize=32)
def _sobol_tables(n: int) -> tuple[torch.Tensor, torch.Tensor]:
    """`2 x n x J` counts of the direction numbers' bits over the set bits of gray(i), i < n
    (float, unscrambled, most significant bit first), and the `J` float64 weights 2^(-1-p)."""
    used = max(1, (n - 1).bit_length())  # direction numbers j < used
    i = torch.arange(n)
    gray = (((i ^ (i >> 1)).unsqueeze(-1) >> torch.arange(used)) & 1).float()  # n x J'
    counts = torch.matmul(gray, _sobol_direction_bits()[:, :used])  # 2 x n x J
    return counts, 2.0 ** -(1.0 + torch.arange(_SOBOL_BITS, dtype=torch.float64))


def sample_actions(space: ActionSpace, n: int, seed: int | Sequence[int]) -> ActionSample:
    """Draw ``n`` distinct actions per batch item by scrambled Sobol sampling.

    Args:
        space: the :class:`ActionSpace`.
        n: number of actions to draw (>= 1).
        seed: an int seed for every batch item, or one seed per batch item (flattened
            ``*B``): the same seed gives the same samples.

    Returns:
        The :class:`ActionSample` (`*B x n`). Where a space holds ``n`` actions or fewer, all
        are returned (in space order) and ``exhausted`` is True.

    Raises:
        InvalidValueError: ``n < 1`` or the number of seeds does not match the batch.
    """
    check_positive_int("n", n)
    batch = space.mask.shape[:-1]
    bf = math.prod(batch)
    seeds = [seed] * bf if isinstance(seed, int) else list(seed)
    for s in seeds:
        check_seed("seed", s)
    if len(seeds) != bf:
        raise InvalidValueError(
            f"seed must be an int or one seed per batch item ({bf}), got {len(seeds)} seeds"
        )
    a = space.mask.shape[-1]
    dtype = space.positions.dtype
    dim = space.positions.shape[-1]  # 2, or 3 over headings
    pos = space.positions.reshape(bf, a, dim)
    mask = space.mask.reshape(bf, a)
    if dim == 3:
        d2 = _pose_distances(space, n, seeds, pos)
    else:
        robot = space.robot.reshape(bf, 2).to(dtype)
        # the snapping below in one pass on CPU (the same choices)
        got = None if not a else sample_nearest(
            lambda: polar_sobol_points(n, seeds, dtype, space.radius), robot, pos, mask
        )  # fmt: skip
        if got is not None:
            index, positions, sample_mask, exhausted = got
            return ActionSample(
                index=index.reshape(*batch, n),
                positions=positions.reshape(*batch, n, dim),
                mask=sample_mask.reshape(*batch, n),
                exhausted=exhausted.reshape(batch),
            )
        u = _sobol_points(n, seeds, dtype).to(pos.device)  # Bf x n x 2
        r = space.radius * u[..., 0].sqrt()
        theta = 2.0 * math.pi * u[..., 1]
        # squared distances dx^2 + dy^2 (the values of ((t - p) ** 2).sum(-1), whose
        # reduction over a last dimension of 2 cost several times these elementwise ops)
        dx = (robot[:, :1] + r * theta.cos()).unsqueeze(2) - pos[..., 0].unsqueeze(1)
        dy = (robot[:, 1:] + r * theta.sin()).unsqueeze(2) - pos[..., 1].unsqueeze(1)
        d2 = dx.mul_(dx).add_(dy.mul_(dy))  # Bf x n x A
    counts = mask.sum(dim=1)
    inf = torch.tensor(math.inf, dtype=dtype, device=pos.device)
    k = min(n, a)
    exhausted = counts <= n
    # greedy in draw order: each point takes the nearest action not yet taken. Where the
    # points' nearest actions are all distinct that is simply each one's nearest (the first
    # minimum over the space is also the first over any subset holding it); the rows with a
    # collision run the sequential greedy (n <= ~20 steps, batched over those rows)
    if k == 0:  # no action slot anywhere in the batch
        index = torch.zeros(bf, 0, dtype=torch.long, device=pos.device)
    else:
        index = torch.where(mask.unsqueeze(1), d2, inf)[:, :k].argmin(dim=2)  # Bf x k
    if k > 1:
        ordered = index.sort(dim=1).values
        clash = ((ordered[:, 1:] == ordered[:, :-1]).any(dim=1) & ~exhausted).nonzero()[:, 0]
        if clash.numel():
            available = mask[clash].clone()
            sub = d2[clash]
            picks = []
            for i in range(k):
                j = torch.where(available, sub[:, i], inf).argmin(dim=1)
                picks.append(j)
                available.scatter_(1, j.unsqueeze(1), False)
            index[clash] = torch.stack(picks, dim=1)
    # exhausted items: every valid action, in space order (valid actions come first)
    all_idx = torch.arange(k, device=pos.device).expand(bf, k)
    index = torch.where(exhausted.unsqueeze(1), all_idx, index)
    sample_mask = torch.arange(k, device=pos.device).unsqueeze(0) < counts.clamp_max(k).unsqueeze(1)
    if k < n:  # fewer action slots than requested: pad to n
        extra = n - k
        index = torch.cat((index, index.new_zeros(bf, extra)), dim=1)
        sample_mask = torch.cat((sample_mask, sample_mask.new_zeros(bf, extra)), dim=1)
    index = torch.where(sample_mask, index, 0)
    if a:
        positions = torch.gather(pos, 1, index.unsqueeze(-1).expand(-1, -1, dim))
    else:  # no action anywhere in the batch
        positions = space.robot.reshape(bf, 1, dim).to(dtype).expand(bf, n, dim)
    return ActionSample(
        index=index.reshape(*batch, n),
        positions=positions.reshape(*batch, n, dim),
        mask=sample_mask.reshape(*batch, n),
        exhausted=exhausted.reshape(batch),
    )


def _pose_distances(
    space: ActionSpace, n: int, seeds: list[int], pos: torch.Tensor
) -> torch.Tensor:
    """`Bf x n x A` snapping distances of ``n`` 3-D Sobol points to the actions over headings.

    Point ``(u0, u1, u2)`` of ``SobolEngine(3, scramble=True, seed)`` maps to the position
    ``robot + radius sqrt(u0) (cos 2 pi u1, sin 2 pi u1)`` and the heading index
    ``round(u2 H) mod H`` (the nearest of the ``H`` headings to ``2 pi u2``); the distance to an
    action is the squared distance of positions, plus 1e9 m^2 where the action's heading is not
    the point's, so a point takes the nearest free cell at its heading and another heading
    only when none is left.
    """
    bf = pos.shape[0]
    dtype, device = pos.dtype, pos.device
    k = space.headings
    u = torch.stack([torch.quasirandom.SobolEngine(3, scramble=True, seed=int(s))
                     .draw(n, dtype=torch.float64) for s in seeds]).to(device)  # fmt: skip
    r = space.radius * u[..., 0].sqrt()
    phi = 2.0 * math.pi * u[..., 1]
    robot = space.robot.reshape(bf, -1)[:, :2].double()
    targets = robot.unsqueeze(1) + torch.stack((r * phi.cos(), r * phi.sin()), dim=-1)
    want = torch.round(u[..., 2] * k).long() % k  # Bf x n
    have = torch.round(pos[..., 2].double() * (k / (2.0 * math.pi))).long() % k  # Bf x A
    d2 = ((targets.to(dtype).unsqueeze(2) - pos[..., :2].unsqueeze(1)) ** 2).sum(-1)
    return d2 + (have.unsqueeze(1) != want.unsqueeze(2)).to(dtype) * 1e9
