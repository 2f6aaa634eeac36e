#!/usr/bin/env python3
"""N user positions drawn uniformly over conference-2ue's free space, for compare.py.

Draws (x, y) uniformly over the union of the regions below (rejection from their bounding
box), drops the positions tessera-sim refuses (inside a wall, on a tile, at the access
point) and prints the first N as compare.py's --users, "X,Y;X,Y;..." in metres to the
millimetre; Tessera fills in the user height (1.5 m). The same seed gives the same users.
"""

import argparse
import random
import subprocess
import sys

# Free space of conference-2ue at user height: (x range, y range) in metres.
REGIONS = (((-4.9, 4.9), (-7.8, 7.4)),    # inner room
           ((5.1, 8.1), (-8.1, 10.5)),    # east corridor
           ((-8.1, -5.1), (-8.1, 10.5)),  # west corridor
           ((-8.1, 8.1), (7.6, 10.5)))    # the AP's hall, north of the partition


def inside(x, y):
    return any(x0 < x < x1 and y0 < y < y1 for (x0, x1), (y0, y1) in REGIONS)


def refusal(tessera, user):
    """Why tessera-sim refuses the user position, or None when it traces it."""
    run = subprocess.run([tessera, "power", "--scenario", "conference-2ue", "--tile-model",
                          "go", "--json", f"--users={user}"], capture_output=True, text=True)
    if run.returncode == 0:
        return None
    if "user position is" not in run.stderr:
        raise SystemExit(f"tessera-sim power: {run.stderr.strip()}")
    return run.stderr.strip()


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("n", type=int, help="number of users")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--tessera", required=True, help="the tessera-sim binary")
    args = ap.parse_args()
    rng = random.Random(args.seed)
    x_range = (min(r[0][0] for r in REGIONS), max(r[0][1] for r in REGIONS))
    y_range = (min(r[1][0] for r in REGIONS), max(r[1][1] for r in REGIONS))
    users = []
    while len(users) < args.n:
        x, y = round(rng.uniform(*x_range), 3), round(rng.uniform(*y_range), 3)
        if not inside(x, y):
            continue
        why = refusal(args.tessera, f"{x},{y}")
        if why:
            print(f"random_users.py: dropped ({x}, {y}): {why}", file=sys.stderr)
        else:
            users.append(f"{x},{y}")
    print(";".join(users))


if __name__ == "__main__":
    main()
