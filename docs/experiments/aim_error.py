"""What aiming at a held (tracked) position costs: the mean received power when every
segment's focal point aims at a position off the user's true one by N(0, s^2) per
horizontal axis, against aiming at the truth. s = 0.25 m is the held error of the
device's tracking at localization sigma = 0.5 m (tessera_shared::tracking, gain 0.26);
s = 0.5 m is holding the raw fix. Patterns: all four segments on one point, or spread on
a ring of radius r around it (a wider, flatter spot). Conference-2ue, one user at a time,
30 seeded positions x 20 error draws, PO tiles, `tessera-sim power --json`.

    cargo build --release -p tessera-firmware-sim --bin tessera-sim
    python3 docs/experiments/aim_error.py target/release/tessera-sim > docs/experiments/aim_error.txt
"""
import json, math, random, subprocess, sys
SIM = sys.argv[1] if len(sys.argv) > 1 else "target/debug/tessera-sim"
rng = random.Random(7)
def power(user, foci):
    f = ";".join("%.4f,%.4f,%.4f" % p for p in foci)
    out = subprocess.run([SIM, "power", "--users", "%.4f,%.4f" % user, "--focus", f, "--json"],
                         capture_output=True, text=True, check=True).stdout
    return json.loads(out)["users"][0]["power_dbm"]
Z = 1.5
users = []
while len(users) < 30:
    u = (rng.uniform(-4.5, 4.5), rng.uniform(-5.5, 4.5))
    try:
        power(u, [(u[0], u[1], Z)] * 4)
    except subprocess.CalledProcessError:
        continue
    users.append(u)
DRAWS = 20
patterns = {"point": [(0, 0)] * 4}
for r in (0.15, 0.3, 0.5):
    patterns["ring %.2f m" % r] = [(r * math.cos(a), r * math.sin(a)) for a in (0, math.pi / 2, math.pi, 3 * math.pi / 2)]
res = {}
for s in (0.25, 0.5):
    for name, pat in patterns.items():
        vals, base = [], []
        for u in users:
            p0 = power(u, [(u[0], u[1], Z)] * 4)
            for _ in range(DRAWS):
                e = (rng.gauss(0, s), rng.gauss(0, s))
                foci = [(u[0] + e[0] + d[0], u[1] + e[1] + d[1], Z) for d in pat]
                vals.append(power(u, foci)); base.append(p0)
        mb, mv = sum(base) / len(base), sum(vals) / len(vals)
        res["s=%.2f %s" % (s, name)] = (mb, mv, mb - mv)
        print("held error %.2f m/axis, %-12s: aimed at truth %.2f dBm, at held %.2f dBm, loss %.2f dB" % (s, name, mb, mv, mb - mv), flush=True)
