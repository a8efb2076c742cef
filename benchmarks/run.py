"""Run every benchmark and rewrite benchmarks/BENCHMARKS.md (``make bench``), or re-measure
some modules' rows in place (``run.py --only bench_raycast bench_fused``)."""

from __future__ import annotations

import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import bench_contention  # noqa: E402
import bench_envs  # noqa: E402
import bench_experiment  # noqa: E402
import bench_explorer  # noqa: E402
import bench_fused  # noqa: E402
import bench_heading  # noqa: E402
import bench_information  # noqa: E402
import bench_mechanisms  # noqa: E402
import bench_models  # noqa: E402
import bench_range  # noqa: E402
import bench_raycast  # noqa: E402
import bench_scale  # noqa: E402
import bench_scaling  # noqa: E402
import bench_strategies  # noqa: E402
import bench_teams  # noqa: E402
from common import machine  # noqa: E402

MODULES = [bench_raycast, bench_information, bench_scaling, bench_scale, bench_heading,
           bench_models, bench_explorer, bench_strategies, bench_teams, bench_envs,
           bench_contention, bench_fused, bench_mechanisms, bench_experiment,
           bench_range]  # fmt: skip


def table_line(r) -> str:
    """One row of the table."""
    peer_ms = "-" if r.peer_ms is None else f"{r.peer_ms:.2f}"
    ours = f"{r.ours_ms:.2f}" if r.unit == "ms" else f"{r.ours_ms:.1f} {r.unit}"
    return f"| {r.figure} | {ours} | {r.peer} | {peer_ms} | {r.ratio} | {r.target} | {r.note} |"


REMEASURED = "**Re-measured:** the rows of "


def newest_remeasured(lines: list[str]) -> list[str]:
    """The table's header with each module named only on its newest "Re-measured" line (the
    first from the top): older mentions are dropped, and a line left with none goes."""
    seen: set[str] = set()
    out: list[str] = []
    for line in lines:
        if line.startswith(REMEASURED):
            names_part, rest = line[len(REMEASURED) :].split(" (`benchmarks/run.py --only`)", 1)
            names = [n for n in names_part.split(", ") if n not in seen]
            seen.update(names_part.split(", "))
            if not names:
                if out and out[-1] == "":
                    out.pop()  # the blank line before it
                continue
            line = REMEASURED + ", ".join(names) + " (`benchmarks/run.py --only`)" + rest
        out.append(line)
    return out


def update(names: list[str]) -> None:
    """Re-measure the rows of the modules ``names`` only (``run.py --only bench_raycast``):
    a row whose figure is in the table is replaced, a new one goes after the module's last
    row there, and a line under the machine names the modules, the date and the machine."""
    path = HERE / "BENCHMARKS.md"
    lines = path.read_text().splitlines()
    by_name = {mod.__name__: mod for mod in MODULES}
    for name in names:
        last = None
        for r in by_name[name].run():
            prefix = f"| {r.figure} |"
            cut = lines.index("## Notes") if "## Notes" in lines else len(lines)
            at = next((i for i, line in enumerate(lines[:cut]) if line.startswith(prefix)), None)
            if at is None:  # after the module's last row, or the table's
                end = max(i for i, line in enumerate(lines[:cut]) if line.startswith("| "))
                at = (last if last is not None else end) + 1
                lines.insert(at, table_line(r))
            else:
                lines[at] = table_line(r)
            last = at
    machine_at = next(i for i, line in enumerate(lines) if line.startswith("**Machine:**"))
    lines.insert(machine_at + 1, "")
    lines.insert(machine_at + 2, f"{REMEASURED}{', '.join(names)} "
                 f"(`benchmarks/run.py --only`), on {machine()}")  # fmt: skip
    lines = newest_remeasured(lines)
    notes = HERE / "NOTES.md"
    if notes.exists():  # the notes as they are now
        cut = lines.index("## Notes") if "## Notes" in lines else len(lines)
        lines = [*lines[:cut], *notes.read_text().strip().splitlines()]
    path.write_text("\n".join(lines) + "\n")


def main() -> None:
    if len(sys.argv) > 2 and sys.argv[1] == "--only":
        update(sys.argv[2:])
        return
    rows = [row for mod in MODULES for row in mod.run()]
    lines = [
        "# Benchmarks",
        "",
        "Written by `make bench` (`benchmarks/run.py`); every figure below was measured in that",
        "run, on this machine. `ratio` is our time over the peer's (below 1: we are faster).",
        "",
        f"**Machine:** {machine()}",
        "",
        "| figure | ours (ms, unless marked) | peer | peer (ms) | ratio | target | note |",
        "|---|---:|---|---:|---:|---|---|",
    ]
    lines += [table_line(r) for r in rows]
    notes = HERE / "NOTES.md"
    if notes.exists():
        lines += ["", notes.read_text().strip()]
    (HERE / "BENCHMARKS.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
