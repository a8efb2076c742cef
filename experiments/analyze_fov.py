"""Does regression gain more over DA when the heading matters? (issue 16) Print markdown.

    python experiments/analyze_fov.py 360 runs/paper50 90 runs/fov90 270 runs/fov270

Arguments come in (field of view in degrees, results folder) pairs. Per map and sample count:
the trials that reached the entropy threshold, DA's mean steps to it, and the regression
strategies' step savings over DA, paired by trial (trial ``t`` of every case has the same start
and Sobol seed), as a mean with its 95 % interval (normal approximation) and as a share of
DA's mean steps. Trials that did not reach the threshold count with their step count
(``max_steps`` at most), as Table 1 of the paper does.
"""

from __future__ import annotations

import math
import sys
from collections import defaultdict
from pathlib import Path

from torch_explore.experiments import read_results


def paired(a: dict[int, float], b: dict[int, float]) -> tuple[float, float, int]:
    """Mean of ``a - b`` over the shared trials, its 95 % half width, and their count."""
    keys = sorted(set(a) & set(b))
    d = [a[k] - b[k] for k in keys]
    n = len(d)
    if n == 0:
        return math.nan, math.nan, 0
    m = sum(d) / n
    sd = math.sqrt(sum((x - m) ** 2 for x in d) / (n - 1)) if n > 1 else math.nan
    return m, 1.96 * sd / math.sqrt(n), n


def main(args: list[str]) -> None:
    print("| field of view | map | samples | reached (DA / GP / SVR) | DA steps | GP saves "
          "[95 % CI] | share | SVR saves [95 % CI] | share |")  # fmt: skip
    print("|---|---|---:|---|---:|---:|---:|---:|---:|")
    for fov, folder in zip(args[::2], args[1::2], strict=True):
        steps: dict[tuple, dict[int, float]] = defaultdict(dict)
        reached: dict[tuple, int] = defaultdict(int)
        for r in read_results(Path(folder)):
            key = (r["map"], r["strategy"], int(r["samples"]))
            steps[key][int(r["trial"])] = float(r["steps"])
            reached[key] += r["terminated"] == "entropy"
        for m in sorted({k[0] for k in steps}):
            for n in sorted({k[2] for k in steps if k[0] == m}):
                da = steps[(m, "da", n)]
                mean_da = sum(da.values()) / len(da) if da else math.nan
                cells = []
                for s in ("gp", "svr"):
                    d, half, _ = paired(da, steps[(m, s, n)])
                    cells += [f"{d:+.1f} [{d - half:+.1f}, {d + half:+.1f}]",
                              f"{100 * d / mean_da:+.1f} %"]  # fmt: skip
                got = " / ".join(f"{reached[(m, s, n)]}/{len(steps[(m, s, n)])}"
                                 for s in ("da", "gp", "svr"))  # fmt: skip
                print(f"| {fov} deg | {m} | {n} | {got} | {mean_da:.1f} | " + " | ".join(cells)
                      + " |")  # fmt: skip


if __name__ == "__main__":
    main(sys.argv[1:])
