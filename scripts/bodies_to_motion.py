#!/usr/bin/env python3
"""Turns a run's bodies.csv into a slide table (t, s) for `block.motion=Table(file: ...)`.

s is the block's displacement from its first row along the slide direction (default the
scene's 45° direction (1, -1)/sqrt(2)); rows with a repeated time are dropped, since the
table's times must increase strictly. Replaying a dynamic run's own trajectory as a prescribed
motion separates the fluid's time-step error from the block's (VALIDATION.md, "What moves the
trough with the step"). The table is read as a monotone cubic by default, so a stop that the
dynamic run made within one step is spread over the rows around it (bodies.csv's interval);
`interpolation: Linear` keeps it at a row, but its velocity then jumps at every row.

    python3 scripts/bodies_to_motion.py RUN/bodies.csv motion.csv [--body block] [--dir 0.7071 -0.7071]
"""
import argparse
import csv
import math


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("bodies")
    ap.add_argument("out")
    ap.add_argument("--body", default=None, help="body name (default: the first)")
    ap.add_argument("--dir", nargs=2, type=float, default=[math.sqrt(0.5), -math.sqrt(0.5)])
    a = ap.parse_args()
    rows = list(csv.DictReader(open(a.bodies)))
    if not rows:
        raise SystemExit(f"{a.bodies}: no rows")
    name = a.body or rows[0]["body"]
    rows = [r for r in rows if r["body"] == name]
    if not rows:
        raise SystemExit(f"{a.bodies}: no rows for body `{name}`")
    n = math.hypot(*a.dir)
    d = (a.dir[0] / n, a.dir[1] / n)
    x0, y0 = float(rows[0]["x"]), float(rows[0]["y"])
    last = -math.inf
    with open(a.out, "w") as f:
        f.write(f"# slide table of body `{name}` from {a.bodies} (scripts/bodies_to_motion.py)\n")
        f.write("t,s\n")
        for r in rows:
            t = float(r["t"])
            if t <= last:
                continue
            s = (float(r["x"]) - x0) * d[0] + (float(r["y"]) - y0) * d[1]
            f.write(f"{t:.9f},{s:.9e}\n")
            last = t


if __name__ == "__main__":
    main()
