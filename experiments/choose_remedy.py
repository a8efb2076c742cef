"""Issue 25, item 3: choose the GP settings for the 0.9 / 0.2 sensor on the trainer's maps only.

    python experiments/choose_remedy.py runs/remedy

``runs/remedy/<name>`` holds the run of ``experiments/settings/remedy/<name>.yaml`` (the
trainer's maps, generator seeds >= 10000; ``refs``: DA 10, SVR 10 and the dense oracle; ``gp_*``:
GP 10 with one set of hyperparameters each; ``samples``: DA, GP and SVR with 20 and 40 samples).
Prints, per case, the mean steps over the trainer's maps (the mean over maps of the per-map
means, with a 95 % t interval over the maps' paired differences against DA with as many
samples) and chooses the GP 10 variant with the fewest mean steps. If that is
the trainer's maximum-likelihood fit (``gp_ml``), ``sensor_hit0.9_miss0.2.yaml``'s GP rows are
already its run on the reported maps; otherwise it writes
``experiments/settings/chosen/sensor_hit0.9_miss0.2.yaml``, that variant on the reported seed-0
maps with the starts of ``sensor_hit0.9_miss0.2.yaml`` (whose DA, SVR and dense rows are its
references). The rule is fixed before the run: fewest mean steps; nothing of the reported maps
enters it.
"""

from __future__ import annotations

import csv
import os
import statistics as st
import sys
from collections import defaultdict
from pathlib import Path

import yaml
from analyze_instances import fmt, interval  # this folder's script (run as a script from it)

HERE = Path(__file__).parent
REMEDY = HERE / "settings" / "remedy"
CHOSEN = HERE / "settings" / "chosen" / "sensor_hit0.9_miss0.2.yaml"


def load(root: Path) -> dict[str, dict[str, dict[int, float]]]:
    """``case -> map -> {trial: steps}``, case ``<run>/<strategy>/<samples>`` (``refs/da/10``)."""
    out: dict = defaultdict(lambda: defaultdict(dict))
    for folder in sorted(p for p in root.iterdir() if p.is_dir()):
        path = folder / "results.csv"
        if not path.exists():
            continue
        with open(path, newline="") as fh:
            for r in csv.DictReader(fh):
                case = f"{folder.name}/{r['strategy']}/{r['samples']}"
                out[case][r["map"]][int(r["trial"])] = float(r["steps"])
    return out


def main(argv: list[str]) -> None:
    cases = load(Path(argv[0]))
    lines = ["| case | mean steps (over maps) | DA - case, as many samples (t interval over maps) "
             "| trials |", "|---|---:|---:|---:|"]  # fmt: skip
    means = {}
    for case, maps in sorted(cases.items()):
        n = case.rsplit("/", 1)[1]
        da = cases.get("refs/da/10" if n == "10" else f"samples/da/{n}", {})
        per_map = [st.mean(t.values()) for t in maps.values()]
        diffs = [st.mean(da[m][t] - maps[m][t] for t in maps[m] if t in da.get(m, {}))
                 for m in maps if set(maps[m]) & set(da.get(m, {}))]  # fmt: skip
        means[case] = st.mean(per_map)
        trials = sum(len(t) for t in maps.values())
        gain = fmt(interval(diffs)) if len(diffs) > 1 else "-"
        lines.append(f"| {case} | {means[case]:.1f} | {gain} | {trials} |")
    print("\n".join(lines))
    gps = {c: v for c, v in means.items() if c.endswith("/gp/10")}
    if not gps:
        print("no GP variant has run yet")
        return
    best = min(gps, key=gps.get)
    name = best.split("/")[0]
    spec = yaml.safe_load((REMEDY / f"{name}.yaml").read_text())
    if name == "gp_ml":
        print(f"\nchosen on the trainer's maps: {name} ({gps[best]:.1f} mean steps), the "
              "trainer's fit: sensor_hit0.9_miss0.2.yaml's GP rows are its run on the reported "
              "maps")  # fmt: skip
        return
    CHOSEN.parent.mkdir(parents=True, exist_ok=True)
    hp = os.path.relpath((REMEDY / spec["hyperparameters"]).resolve(), CHOSEN.parent.resolve())
    print(f"\nchosen on the trainer's maps: {name} ({gps[best]:.1f} mean steps), {hp}")
    head = [
        "# Issue 25, item 3: the GP variant for the 0.9 / 0.2 sensor chosen on the TRAINER's maps",
        f"# (written by experiments/choose_remedy.py from runs/remedy: {name}, the fewest mean",
        "# steps of the GP variants there), run on the seed-0 maps with the starts and seeds of",
        "# ../sensor_hit0.9_miss0.2.yaml, whose DA, SVR and dense rows are its references.",
    ]
    body = {
        "maps": ["maze", "unstructured"], "map_seed": 0, "strategies": ["gp"], "samples": [10],
        "trials": 50, "seed": 0, "max_steps": 3000, "batch_size": 50, "oracle_trials": 10,
        "hyperparameters": hp, "info_threshold": 1.0, "entropy_fraction": 0.9,
        "prob_hit": 0.9, "prob_miss": 0.2,
    }  # fmt: skip
    CHOSEN.write_text("\n".join(head) + "\n" + yaml.safe_dump(body, sort_keys=False))
    print(f"wrote {CHOSEN}")


if __name__ == "__main__":
    main(sys.argv[1:])
