#!/usr/bin/env python3
"""A drop of water at rest on a plane wall, in 2D or 3D: the case, and its reading from frames.

The 2D form is `jetsph validate`'s wetting check (src/validation/wetting.rs): a box of water on
the wall y = 0, no gravity, sigma = 0.0728 N/m, nu = 2e-3 m^2/s (the drop creeps to its cap),
alpha = 0.1, c0 = 2 m/s, wall strength 2 m^2/s^2, symplectic. The 3D form is the same box with
a third axis as deep as it is wide: the case of the suite's 3D checks (`contact-angle-3d-60`,
`-90`, `-120`) but for its gauges and frames. The suite reads extent gauges; this script reads
the frames (the centroid, every particle).

The box is 2 * half-width spacings wide (dx = 1 mm) and tan(theta / 2) of its half-width tall
(at least half of it), as the 2D check's.

Read per frame (the frames' CSV and `summary.json`'s times):
- the centroid and how far it has moved along the wall since the first frame (a drop at rest
  on a wall should not move at all);
- the cap height H (the top particle plus dx/2) and the angle of a circular (2D) or spherical
  (3D) cap of that height and of the drop's area (2D: H^2 / A = (1 - cos t)^2 /
  (t - sin t cos t)) or volume (3D: V = pi H^3 (3 / (1 - cos t) - 1) / 3);
- the angle from H and the base's half-width a (the first row's reach plus dx/2):
  tan(t / 2) = H / a; the two readings part when the drop is no cap;
- the fastest particle's speed.

Usage (standard library only):
    drop-on-wall.py case --angle 90 --half-width 12 --end 2 --dimensions 3 > drop.json
    jetsph run drop.json --out DIR        (or the core bench: throughput 1 1 drop.json out=DIR)
    drop-on-wall.py read DIR              (DIR holds summary.json and frames/; without a
                                          summary, as of a run still going, the time column
                                          is the frame's index)
"""

import argparse
import csv
import json
import math
import os
import sys

DX = 0.001


def case(angle, half_width, end, dimensions, interval):
    half = half_width * DX
    height = half * max(math.tan(math.radians(angle) / 2.0), 0.5)
    far = (4.0 if dimensions == 3 else 6.0) * half
    if dimensions == 3:
        origin, up = [0.0, 0.0, 0.0], [0.0, 1.0, 0.0]
        block = {"type": "box", "min": [-half, 0.0, -half], "max": [half, height, half]}
        domain = {"min": [-far, -half, -far], "max": [far, far, far]}
    else:
        origin, up = [0.0, 0.0], [0.0, 1.0]
        block = {"type": "box", "min": [-half, 0.0], "max": [half, height]}
        domain = {"min": [-far, -half], "max": [far, far]}
    return {
        "name": f"drop-on-wall-{dimensions}d-{angle:g}",
        "description": f"A drop of water at rest on a wall at {angle:g} degrees, "
        f"{2 * half_width:g} dx across, no gravity.",
        "dimensions": dimensions,
        "fluid": {
            "density": 1000.0,
            "sound_speed": 2.0,
            "kinematic_viscosity": 2e-3,
            "surface_tension": 0.0728,
        },
        "particle_spacing": DX,
        "artificial_viscosity": {"alpha": 0.1},
        "boundary": {"strength": 2.0},
        "walls": [
            {"type": "plane", "point": origin, "normal": up, "contact_angle_deg": angle}
        ],
        "fluid_blocks": [block],
        "domain": domain,
        "time": {"end": end, "output_interval": interval, "integrator": "symplectic"},
    }


def bisect(f, lo, hi):
    """The root of an increasing f on [lo, hi]."""
    for _ in range(100):
        mid = 0.5 * (lo + hi)
        if f(mid) < 0.0:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def cap_angle(height, size, dimensions):
    """The angle (degrees) of a cap of this height and area (2D) or volume (3D)."""
    if dimensions == 2:
        target = height * height / size
        ratio = lambda t: (1.0 - math.cos(t)) ** 2 / (t - math.sin(t) * math.cos(t))
        return math.degrees(bisect(lambda t: ratio(t) - target, 1e-6, math.pi))
    volume = lambda t: math.pi * height**3 * (3.0 / (1.0 - math.cos(t)) - 1.0) / 3.0
    return math.degrees(bisect(lambda t: size - volume(t), 1e-4, math.pi - 1e-4))


def read(directory):
    try:
        with open(os.path.join(directory, "summary.json")) as f:
            summary = json.load(f)
        frames = [(frame["time"], frame["csv"]) for frame in summary["frames"]]
    except FileNotFoundError:
        # A run still going: its frames so far, by index.
        names = sorted(os.listdir(os.path.join(directory, "frames")))
        frames = [(float(k), os.path.join("frames", name))
                  for k, name in enumerate(names) if name.endswith(".csv")]
        if not frames:
            sys.exit(f"{directory}: no summary.json and no frames/*.csv")
        with open(os.path.join(directory, frames[0][1])) as f:
            summary = {"dimensions": 3 if "z" in f.readline().split(",") else 2}
    dimensions = summary["dimensions"]
    axes = ["x", "y", "z"][:dimensions]
    start = None
    print("time_s particles centroid_mm moved_mm height_mm angle_deg angle_from_base_deg "
          "peak_speed_mm_s")
    for time, path in frames:
        with open(os.path.join(directory, path)) as f:
            rows = list(csv.DictReader(f))
        if not rows:
            print(f"{time:.3f} 0")
            continue
        n = len(rows)
        x = [[float(r[a]) for a in axes] for r in rows]
        centroid = [sum(p[k] for p in x) / n for k in range(dimensions)]
        along = [k for k in range(dimensions) if k != 1]
        if start is None:
            start = centroid
        moved = math.sqrt(sum((centroid[k] - start[k]) ** 2 for k in along))
        height = max(p[1] for p in x) + 0.5 * DX
        size = n * DX**dimensions
        angle = cap_angle(height, size, dimensions)
        base = [math.sqrt(sum((p[k] - centroid[k]) ** 2 for k in along))
                for p in x if p[1] < DX]
        from_base = (2.0 * math.degrees(math.atan(height / (max(base) + 0.5 * DX)))
                     if base else float("nan"))
        speed = max(math.sqrt(sum(float(r["v" + a]) ** 2 for a in axes)) for r in rows)
        print(f"{time:.3f} {n} "
              + ",".join(f"{c * 1e3:+.3f}" for c in centroid)
              + f" {moved * 1e3:.3f} {height * 1e3:.2f} {angle:.2f} {from_base:.2f}"
              f" {speed * 1e3:.2f}")


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    make = sub.add_parser("case", help="print the case")
    make.add_argument("--angle", type=float, required=True, help="contact angle, degrees")
    make.add_argument("--half-width", type=float, default=12.0, help="in spacings")
    make.add_argument("--end", type=float, default=2.5, help="s")
    make.add_argument("--dimensions", type=int, choices=[2, 3], default=3)
    make.add_argument("--interval", type=float, default=0.25, help="between frames, s")
    look = sub.add_parser("read", help="read a run's frames")
    look.add_argument("directory")
    args = parser.parse_args()
    if args.command == "case":
        value = case(args.angle, args.half_width, args.end, args.dimensions, args.interval)
        json.dump(value, sys.stdout, indent=1)
        print()
    else:
        read(args.directory)


if __name__ == "__main__":
    main()
