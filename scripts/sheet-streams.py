#!/usr/bin/env python3
"""The round jet's sheet below the impingement point, counted from particle frames.

docs/paper-reproduction.md ("The round jet at Fr 2 with surface tension") gives the columns:

- the fluid within `band` (3 dx) of the wall, in rows dx high from 10 to 50 mm below the
  impingement height, each row cut along the wall (across gravity) into dx-wide bins; a bin is
  wet when a particle is in it;
- a stream is a run of wet bins, two or more dry bins parting two streams (a single dry bin
  inside a run does not), its width the run's (first to last wet bin, dx each);
- streams per row: the mean over the rows of all frames (a dry row counts, with none);
  stream width: the mean over the rows that have streams of each row's mean stream width (the
  mean over all streams, which weighs the rows of many narrow streams more, is printed too);
  wet fraction: a row's wet bins over the bins between its outermost wet ones, the mean over
  the rows that have any;
- fluid off the wall: the particles more than band from the wall and over 5 mm below the
  impingement height, per frame (the mean over the frames), beside all the fluid over 5 mm
  below the impingement height ("of"); particles per wet bin: the fluid in the rows' band over
  their wet bins.

The impingement height is where the ballistic path of the first inlet's centre meets the first
wall (the gauges' definition, docs/case-format.md), computed from the job's case.

Usage (standard library only):
    sheet-streams.py http://127.0.0.1:8093 JOB_ID [--times 0.40:0.50:0.02]
    sheet-streams.py --dir FRAMES_DIR --case CASE.json   (every *.csv in the directory)
Either form takes --dx, --wall-x and --impingement-y to override what the case gives.
"""

import argparse
import csv
import glob
import io
import json
import math
import os
import sys

from jet_case import fetch, impingement


def read_frame(text):
    """The particles' (x, y, z) from a frame CSV (`x,y,z,vx,vy,vz,density,pressure`)."""
    rows = csv.reader(io.StringIO(text))
    header = next(rows)
    ix, iy, iz = header.index("x"), header.index("y"), header.index("z")
    return [(float(r[ix]), float(r[iy]), float(r[iz])) for r in rows if r]


def streams_of(bins):
    """The runs of wet bins in one row (sorted bin indices), two or more dry bins parting two."""
    runs = []
    start = prev = bins[0]
    for b in bins[1:]:
        if b - prev > 2:  # two or more dry bins between
            runs.append((start, prev))
            start = b
        prev = b
    runs.append((start, prev))
    return runs


def count(frames, wall_x, side, y_imp, dx, band):
    """The table's columns over the frames (each a list of positions); the fluid is on the
    side of the wall x = wall_x that its normal's sign `side` points to."""
    rows_n = int(round(0.040 / dx))
    top = y_imp - 0.010
    per_row_streams = []
    widths = []
    row_widths = []
    wet_fractions = []
    in_rows = wet_total = 0
    off_wall = []
    below = []
    for particles in frames:
        rows = [set() for _ in range(rows_n)]
        off = low = 0
        for x, y, z in particles:
            on_wall = (x - wall_x) * side <= band
            if y < y_imp - 0.005:
                low += 1
                if not on_wall:
                    off += 1
            if not on_wall or y >= top:
                continue
            row = int(math.floor((top - y) / dx))
            if row >= rows_n:
                continue
            rows[row].add(int(math.floor(z / dx)))
            in_rows += 1
        off_wall.append(off)
        below.append(low)
        for wet in rows:
            if not wet:
                per_row_streams.append(0)
                continue
            bins = sorted(wet)
            runs = streams_of(bins)
            per_row_streams.append(len(runs))
            row = [(e - s + 1) * dx for s, e in runs]
            widths.extend(row)
            row_widths.append(sum(row) / len(row))
            wet_fractions.append(len(bins) / (bins[-1] - bins[0] + 1))
            wet_total += len(bins)
    mean = lambda v: sum(v) / len(v) if v else float("nan")
    return {
        "frames": len(frames),
        "rows per frame": rows_n,
        "streams per row": mean(per_row_streams),
        "stream width (mm)": 1e3 * mean(row_widths),
        "stream width over all streams (mm)": 1e3 * mean(widths),
        "wet fraction": mean(wet_fractions),
        "fluid off the wall (particles per frame)": mean(off_wall),
        "fluid over 5 mm below the impingement height (particles per frame)": mean(below),
        "particles per wet bin": in_rows / wet_total if wet_total else float("nan"),
    }


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("url", nargs="?", help="server, e.g. http://127.0.0.1:8093")
    p.add_argument("job", nargs="?", help="job id")
    p.add_argument("--dir", help="a directory of frame CSVs instead of a server")
    p.add_argument("--case", help="the case JSON (with --dir)")
    p.add_argument("--times", default="0.40:0.50:0.02", help="start:end:step, s (server)")
    p.add_argument("--dx", type=float)
    p.add_argument("--wall-x", type=float, help="the wall plane x = const, m (its normal -x)")
    p.add_argument("--impingement-y", type=float)
    p.add_argument("--save", help="with a server: also write the frames' CSVs here")
    args = p.parse_args()

    case = None
    texts = []
    if args.dir:
        if args.case:
            with open(args.case) as f:
                case = json.load(f)
        for path in sorted(glob.glob(os.path.join(args.dir, "*.csv"))):
            with open(path) as f:
                texts.append(f.read())
    elif args.url and args.job:
        base = args.url.rstrip("/")
        job = json.loads(fetch(f"{base}/v1/jobs/{args.job}"))
        case = job.get("case")
        start, end, step = (float(v) for v in args.times.split(":"))
        wanted = [start + k * step for k in range(int(round((end - start) / step)) + 1)]
        frames = json.loads(fetch(f"{base}/v1/jobs/{args.job}/frames"))["frames"]
        for t in wanted:
            frame = min(frames, key=lambda f: abs(f["time"] - t))
            if abs(frame["time"] - t) > 1e-6 * max(1.0, t) + 1e-9:
                sys.exit(f"no frame at t = {t} s")
            text = fetch(f"{base}/v1/jobs/{args.job}/frames/{frame['index']}?format=csv")
            text = text.decode()
            if args.save:
                os.makedirs(args.save, exist_ok=True)
                with open(os.path.join(args.save, f"{frame['index']:04d}.csv"), "w") as f:
                    f.write(text)
            texts.append(text)
    else:
        p.error("give a server URL and a job id, or --dir")
    if not texts:
        sys.exit("no frames")

    wall_x = y_imp = dx = None
    side = -1.0
    if case is not None:
        wall_x, side, y_imp, dx = impingement(case)
    wall_x = args.wall_x if args.wall_x is not None else wall_x
    y_imp = args.impingement_y if args.impingement_y is not None else y_imp
    dx = args.dx if args.dx is not None else dx
    if None in (wall_x, y_imp, dx):
        sys.exit("no case: give --dx, --wall-x and --impingement-y")
    band = 3.0 * dx
    result = count([read_frame(t) for t in texts], wall_x, side, y_imp, dx, band)
    print(f"dx {1e3 * dx:.4g} mm, wall at x = {wall_x} m, band {1e3 * band:.4g} mm, "
          f"impingement height y = {1e3 * y_imp:.3f} mm")
    for key, value in result.items():
        print(f"{key}: {value:.4g}" if isinstance(value, float) else f"{key}: {value}")


if __name__ == "__main__":
    main()
