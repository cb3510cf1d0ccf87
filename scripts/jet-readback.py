#!/usr/bin/env python3
"""A finished jet job read back from the server: its gauges and the figures that
docs/paper-reproduction.md ("The missing physics: surface tension and wetting") takes from its
particle frames.

- gauges: per column, the mean over the run's second half with its 95% interval (batch means,
  the server's summary), the maximum, and the means over the two halves of that window; the
  fountain's first peak (its largest value over t <= --peak-until, 0.4 s) and when;
- the counters of the run's summary (steps, rate evaluations, particles at the end);
- the Lennard-Jones force on the first wall recomputed from the frames of the second half, per
  frame and averaged: D / r ((r0 / r)^p1 - (r0 / r)^p2) per unit mass for r < r0, r the
  particle's distance to the wall plus dx/2 (`crates/jetsph-core/src/lennard_jones.rs`, eq. 5
  of the seed paper), the mass rho0 dx^D; split by height about the impingement point (2D: within
  20 mm of it and 20-100 mm above; 3D: over 5 mm below its height, within 5 mm, above), with
  the particles a frame within r0 of the wall;
- 2D only: the x-momentum flux carried back upstream through a strip 5 mm wide about x =
  --strip (default -0.115 m, the 30 degree plane jet's), sum(m vx^2) / 5 mm over the fluid with
  vx < 0 (N/m), and its flux-weighted speed sum(m vx^2) / sum(m |vx|), at t = 0.6, 0.7, ... 1.0
  s; and the trickle below the nozzle: the fluid below y = --trickle-below (0.02 m) and beyond
  x = --trickle-beyond (0.015 m), and how much of it lies within 3 dx of the wall, at t = 0.24,
  0.5, 0.6, 0.8 and 1.0 s.

The impingement point is the gauges' (where the ballistic path of the first inlet's centre
meets the first wall, docs/case-format.md). The first wall must be a plane x = const.

Usage (standard library only):
    jet-readback.py http://127.0.0.1:8093 JOB_ID
"""

import argparse
import csv
import functools
import io
import json
import math
import sys

from jet_case import fetch, impingement


def mean(values):
    return sum(values) / len(values) if values else float("nan")


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("server")
    parser.add_argument("job")
    parser.add_argument("--peak-until", type=float, default=0.4)
    parser.add_argument("--strip", type=float, default=-0.115)
    parser.add_argument("--trickle-below", type=float, default=0.02)
    parser.add_argument("--trickle-beyond", type=float, default=0.015)
    args = parser.parse_args()
    base = args.server.rstrip("/") + f"/v1/jobs/{args.job}"

    job = json.loads(fetch(base))
    if job["status"] != "succeeded":
        sys.exit(f"job {args.job} is {job['status']}, not succeeded")
    case, summary = job["case"], job.get("summary") or {}
    wall_x, side, y_imp, dx = impingement(case)
    dims = case["dimensions"]
    mass = case["fluid"]["density"] * dx**dims
    boundary = case["boundary"]
    strength, p1, p2 = boundary["strength"], boundary.get("p1", 5), boundary.get("p2", 3)
    r0 = boundary.get("r0") or dx
    end = case["time"]["end"]

    print(f"job {args.job}: {case['name']}, {dims}D, dx {dx * 1e3:g} mm, wall x = {wall_x} m, "
          f"impingement height {y_imp * 1e3:.2f} mm; solver wall {job.get('wall_seconds'):.0f} s")
    print("steps {steps}, rate evaluations {force_evaluations}, rejected {rejected_steps}, "
          "particles at the end {particles_final}".format(**summary))

    metrics = json.loads(fetch(base + "/metrics?limit=100000"))
    times, series = metrics["time"], metrics["series"]
    for name, stats in metrics["summary"].items():
        if not stats.get("max"):
            continue
        halves = [mean([v for t, v in zip(times, series[name]) if lo <= t <= hi and v is not None])
                  for lo, hi in ((end / 2, 0.75 * end), (0.75 * end, end))]
        print(f"{name}: mean {stats['mean']:.6g} +/- {stats['mean_ci95']:.2g}, max {stats['max']:.6g}; "
              f"halves {halves[0]:.6g}, {halves[1]:.6g}")
    if "fountain" in series:
        early = [(v, t) for t, v in zip(times, series["fountain"])
                 if v is not None and t <= args.peak_until]
        if early:
            peak, when = max(early)
            print(f"fountain first peak: {peak:.4f} m at {when:.3f} s")

    frames = {round(f["time"], 6): f["index"] for f in json.loads(fetch(base + "/frames"))["frames"]}

    @functools.cache
    def frame(t):
        index = frames.get(round(t, 6))
        if index is None:
            return None
        rows = csv.DictReader(io.StringIO(fetch(f"{base}/frames/{index}?format=csv").decode()))
        return [{k: float(v) for k, v in row.items()} for row in rows]

    def gap(p):
        return (p["x"] - wall_x) * side

    def lennard_jones(p):
        r = gap(p) + 0.5 * dx
        if r <= 0.0 or r >= r0:
            return 0.0
        q = r0 / r
        return strength / r * (q**p1 - q**p2)

    if dims == 2:
        parts = {"within 20 mm": lambda y: abs(y - y_imp) <= 0.02,
                 "20-100 mm above": lambda y: 0.02 < y - y_imp <= 0.10}
        unit = "N/m"
    else:
        parts = {"over 5 mm below": lambda y: y < y_imp - 0.005,
                 "within 5 mm": lambda y: abs(y - y_imp) <= 0.005,
                 "above": lambda y: y > y_imp + 0.005}
        unit = "N"
    interval = case["time"]["output_interval"]
    second_half = [k * interval for k in range(round(end / interval) + 1) if k * interval >= end / 2 - 1e-9]
    totals, shares, counts = [], {k: [] for k in parts}, {k: [] for k in parts}
    for t in second_half:
        particles = frame(t)
        if particles is None:
            continue
        forces = [(p["y"], mass * lennard_jones(p)) for p in particles]
        totals.append(sum(f for _, f in forces))
        for name, inside in parts.items():
            shares[name].append(sum(f for y, f in forces if inside(y)))
            counts[name].append(sum(1 for y, f in forces if f and inside(y)))
    print(f"Lennard-Jones force from {len(totals)} frames: {mean(totals):.4g} {unit}; " + "; ".join(
        f"{name} {mean(shares[name]):.4g} ({mean(counts[name]):.0f} particles within r0)" for name in parts))

    if dims == 2:
        fluxes, speeds = [], []
        for t in (0.6, 0.7, 0.8, 0.9, 1.0):
            particles = frame(t)
            if particles is None:
                continue
            back = [p for p in particles if abs(p["x"] - args.strip) < 0.0025 and p["vx"] < 0.0]
            momentum = sum(mass * p["vx"] ** 2 for p in back)
            fluxes.append(momentum / 0.005)
            carried = sum(mass * abs(p["vx"]) for p in back)
            speeds.append(momentum / carried if carried else float("nan"))
        if fluxes:
            spread = math.sqrt(sum((f - mean(fluxes)) ** 2 for f in fluxes) / max(len(fluxes) - 1, 1))
            print(f"back flux through x = {args.strip} m: {mean(fluxes):.2f} N/m (standard error "
                  f"{spread / math.sqrt(len(fluxes)):.2f}; frames {', '.join(f'{f:.1f}' for f in fluxes)}); "
                  f"flux-weighted speed {mean(speeds):.3f} m/s")
        for t in (0.24, 0.5, 0.6, 0.8, 1.0):
            particles = frame(t)
            if particles is None:
                continue
            below = [p for p in particles if p["y"] < args.trickle_below and p["x"] > args.trickle_beyond]
            near = [p for p in below if gap(p) < 3 * dx]
            lowest = f", the lowest at y = {min(p['y'] for p in near):.3f} m" if near else ""
            print(f"trickle at t = {t} s: {len(below)} particles, {len(near)} within 3 dx of the "
                  f"wall{lowest}")


if __name__ == "__main__":
    main()
