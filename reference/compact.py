#!/usr/bin/env python3
"""Store committed reference runs compactly (maintainers' tool, not run by CI).

    python3 reference/compact.py reference/her/reach_report ...

For every run directory below the given folders:
- each CSV over 3 kB becomes FILE.csv.gz (gzip -9, no timestamp), which
  `hammerlab summary` and `hammerlab plot` read as they read FILE.csv; its
  wall-clock columns are rounded first (the only change to any value):
  total_time, eval_total_time, eval_time, wall_s and planner_ms* to 0.01 s/ms,
  fps, updates_per_s and env_steps_per_s to whole numbers. Every other column
  keeps its exact text.
- checkpoints (*.safetensors) and TensorBoard event files are deleted: a
  run is seeded and deterministic, so its command and config.yaml make the
  checkpoint again (docs/runs.md, "Reproducing a reference run").
"""

import csv
import gzip
import io
import os
import sys

BIG = 3_000
ROUND = {
    "total_time": 2, "eval_total_time": 2, "eval_time": 2, "wall_s": 2,
    "planner_ms": 2, "planner_ms_mean": 2,
    "fps": 0, "updates_per_s": 0, "env_steps_per_s": 0,
}


def rounded(text, digits):
    if text == "":
        return text
    v = float(text)
    return str(int(round(v))) if digits == 0 else repr(round(v, digits))


def compact_csv(path):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    if not rows:
        return
    header = rows[0]
    cols = {i: ROUND[c] for i, c in enumerate(header) if c in ROUND}
    out = io.StringIO()
    w = csv.writer(out, lineterminator="\n")
    w.writerow(header)
    for r in rows[1:]:
        for i, d in cols.items():
            if i < len(r):
                r[i] = rounded(r[i], d)
        w.writerow(r)
    with open(path + ".gz", "wb") as f:
        f.write(gzip.compress(out.getvalue().encode(), 9, mtime=0))
    os.remove(path)


def main(folders):
    for folder in folders:
        for root, _, names in os.walk(folder):
            for n in names:
                p = os.path.join(root, n)
                if n.endswith(".safetensors"):
                    os.remove(p)
                elif n.startswith("events.out.tfevents"):
                    os.remove(p)
                elif n.endswith(".csv") and os.path.getsize(p) > BIG:
                    compact_csv(p)


if __name__ == "__main__":
    if len(sys.argv) < 2:
        sys.exit("usage: compact.py FOLDER...")
    main(sys.argv[1:])
