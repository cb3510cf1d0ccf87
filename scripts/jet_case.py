"""What the jet scripts (sheet-streams.py, jet-readback.py) share: reading the server, and the
geometry of a jet case's first wall and inlet. Standard library only."""

import math
import sys
import urllib.request


def fetch(url):
    with urllib.request.urlopen(url) as response:
        return response.read()


def impingement(case):
    """The wall's x (a plane with its normal along x), its normal's sign, the impingement
    height (m) and dx (m)."""
    dx = case["particle_spacing"]
    wall = case["walls"][0]
    if wall.get("type", "plane") != "plane" or abs(abs(wall["normal"][0]) - 1.0) > 1e-12:
        sys.exit("the first wall must be a plane x = const")
    wall_x = wall["point"][0]
    side = 1.0 if wall["normal"][0] > 0 else -1.0
    inlet = case["inlets"][0]
    c = inlet["center"]
    d = inlet["direction"]
    norm = math.sqrt(sum(v * v for v in d))
    ux = inlet["speed"] * d[0] / norm
    uy = inlet["speed"] * d[1] / norm
    gx = case["gravity"][0]
    gy = case["gravity"][1]
    # x(t) = c_x + ux t + gx t^2 / 2 = wall_x: the first positive root.
    a, b, r = 0.5 * gx, ux, c[0] - wall_x
    if abs(a) < 1e-15:
        t = -r / b
    else:
        disc = b * b - 4.0 * a * r
        roots = [(-b + s * math.sqrt(disc)) / (2.0 * a) for s in (1.0, -1.0)]
        t = min(x for x in roots if x > 0.0)
    return wall_x, side, c[1] + uy * t + 0.5 * gy * t * t, dx
