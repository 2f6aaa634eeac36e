#!/usr/bin/env python3
"""Sionna RT's PathSolver against `tessera-sim power --tile-model go` for one tile pose.

tessera-sim exports the scene (walls and tiles at the pose) and answers the power query;
Sionna RT traces the same scene (specular only, max depth 2, dual-polarized ports at
both ends). Each Sionna path is kept once per distinct sequence of interaction points
(1 mm), classified by that sequence into a family and summed incoherently. See README.md.
"""

import argparse
import csv
import json
import os
import re
import subprocess
import time
from pathlib import Path

import numpy as np

# Debian's LLVM 14 cannot run Dr.Jit's kernels; libllvm19 installs this one.
os.environ.setdefault("DRJIT_LIBLLVM_PATH", "/usr/lib/x86_64-linux-gnu/libLLVM.so.19.1")
import mitsuba as mi  # noqa: E402  (after DRJIT_LIBLLVM_PATH)
from sionna.rt import PathSolver, PlanarArray, Receiver, Transmitter, load_scene  # noqa: E402
from sionna.rt.constants import InteractionType  # noqa: E402

FAMILIES = ("los", "wall", "tile", "wall-tile", "tile-wall", "tile-tile")
FLOOR_DBM = -150.0  # Tessera's power floor (rt::POWER_FLOOR_DBM)
SAME_POINT_M = 1e-3  # two paths are one when every interaction point agrees this closely
TESSERA_MAX_USERS = 8  # users per `tessera-sim power` call (shared limits::MAX_USERS)
TILE_MESH = "tiles"  # export-scene writes mesh-tiles (all tiles) and mesh-wall-{i}


def dbm(mw):
    return max(10 * float(np.log10(mw)), FLOOR_DBM) if mw > 0 else FLOOR_DBM


def family(names):
    kinds = ["tile" if n == TILE_MESH else "wall" for n in names]
    if not kinds:
        return "los"
    return "-".join(kinds) if "tile" in kinds else "wall"


def tessera(args, *command):
    run = subprocess.run([args.tessera, *command, "--scenario", args.scenario],
                         capture_output=True, text=True)
    if run.returncode != 0:
        raise SystemExit(f"tessera-sim {command[0]}: {run.stderr.strip()}")
    return run.stdout


def tessera_power(args, users):
    """Tessera's answer per user (position with the height filled in, powers)."""
    pose = (["--focus", args.focus] if args.focus
            else ["--no-reflectors"] if args.no_reflectors else ["--rest"])
    answers = []
    for i in range(0, len(users), TESSERA_MAX_USERS):
        chunk = ";".join(users[i:i + TESSERA_MAX_USERS])
        out = tessera(args, "power", "--tile-model", "go", "--json", *pose, "--users", chunk)
        answers += json.loads(out)["users"]
    return answers


def sionna_paths(scene_dir, positions, samples):
    """Per user, the deduplicated paths: tx, family, objects, points, power_dbm."""
    devices = json.loads((scene_dir / "devices.json").read_text())
    scene = load_scene(str(scene_dir / "scene.xml"), merge_shapes=False)
    scene.frequency = devices["frequency_hz"]
    transmitters = devices["transmitters"]
    patterns = {t["pattern"] for t in transmitters}
    if len(patterns) != 1:
        raise SystemExit(f"Sionna RT has one array for all transmitters; got {patterns}")
    scene.tx_array = PlanarArray(num_rows=1, num_cols=1, pattern=patterns.pop(),
                                 polarization="cross")
    scene.rx_array = PlanarArray(num_rows=1, num_cols=1, pattern="iso", polarization="cross")
    for t in transmitters:
        scene.add(Transmitter(name=t["name"], position=mi.Point3f(t["position"]),
                              look_at=mi.Point3f(t["look_at"]), power_dbm=t["power_dbm"]))
    for k, p in enumerate(positions):
        scene.add(Receiver(name=f"user-{k}", position=mi.Point3f(p)))
    # Candidates are kept per (source, receiver) under one cap per source, dropped silently
    # past it: 1e6 for 12 users lost tile and wall-tile paths; 1e6 per user is converged.
    paths = PathSolver(deterministic=True)(
        scene, max_depth=2, samples_per_src=samples,
        max_num_paths_per_src=10**6 * len(positions), los=True,
        specular_reflection=True, diffuse_reflection=False, refraction=False,
        diffraction=False)
    a_re, a_im = (np.array(x) for x in paths.a)  # [rx, rx port, tx, tx port, path]
    # Unpolarized power: mean over the transmit ports of the sum over the receive ports.
    gain = (a_re**2 + a_im**2).sum(axis=1).mean(axis=2)  # [rx, tx, path]
    valid = np.array(paths.valid)  # [rx, tx, path]
    kinds = np.array(paths.interactions)  # [depth, rx, tx, path]
    objects = np.array(paths.objects)
    vertices = np.array(paths.vertices)  # [depth, rx, tx, path, 3]
    names = {o.object_id: name for name, o in scene.objects.items()}
    per_user = []
    for r in range(len(positions)):
        kept = []
        for t, tx in enumerate(transmitters):
            for p in np.flatnonzero(valid[r, t]):
                depth = np.flatnonzero(kinds[:, r, t, p] != InteractionType.NONE)
                points = vertices[depth, r, t, p]
                if any(k["tx"] == tx["name"] and k["_points"].shape == points.shape
                       and np.abs(k["_points"] - points).max(initial=0) < SAME_POINT_M
                       for k in kept):
                    continue
                hit = [names[int(objects[i, r, t, p])] for i in depth]
                kept.append({"tx": tx["name"], "family": family(hit), "objects": hit,
                             "points": points.round(4).tolist(), "_points": points,
                             "power_dbm": tx["power_dbm"] + 10 * float(np.log10(gain[r, t, p]))})
        for k in kept:
            del k["_points"]
        per_user.append(kept)
    return per_user


def compare(args):
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    focus = ["--focus", args.focus] if args.focus else []
    tessera(args, "export-scene", "--out", str(out), *focus)
    if args.no_reflectors:
        xml = out / "scene.xml"
        xml.write_text(re.sub(r' *<shape[^>]*id="mesh-tiles">.*?</shape>\n', "", xml.read_text(),
                              flags=re.S))
    users = [u for u in args.users.split(";") if u.strip()]
    answers = tessera_power(args, users)
    start = time.perf_counter()
    paths = sionna_paths(out, [a["position"] for a in answers], args.samples)
    trace_s = time.perf_counter() - start
    rows = []
    for answer, user_paths in zip(answers, paths):
        mw = {f: sum(10 ** (p["power_dbm"] / 10) for p in user_paths if p["family"] == f)
              for f in FAMILIES}
        sionna = dbm(sum(mw.values()))
        rows.append({"position": answer["position"], "sionna_dbm": sionna,
                     "tessera_dbm": answer["power_dbm"],
                     "diff_db": sionna - answer["power_dbm"],
                     "sionna_family_dbm": {f: dbm(mw[f]) for f in FAMILIES},
                     "tessera": answer, "sionna_paths": user_paths})
    pose = args.label or (f"focus {args.focus}" if args.focus
                          else "no reflectors" if args.no_reflectors else "rest")
    return {"scenario": args.scenario, "pose": pose, "samples": args.samples,
            "trace_s": trace_s, "users": rows}


def print_table(result):
    print(f"{result['scenario']}, {result['pose']}: Sionna trace {result['trace_s']:.1f} s; "
          "diff = Sionna - Tessera; Sionna families and Tessera walls/segments in dBm")
    head = "".join(f"{f:>10}" for f in FAMILIES)
    segments = len(result["users"][0]["tessera"]["segment_power_dbm"])
    tess = "".join(f"{'T seg' + str(s):>8}" for s in range(segments))
    print(f"{'user':>20} {'Sionna':>8} {'Tessera':>8} {'diff':>6} |{head} | {'T walls':>8}{tess}")
    for u in result["users"]:
        pos = "(" + ", ".join(f"{c:.2f}" for c in u["position"]) + ")"
        fam = "".join(f"{u['sionna_family_dbm'][f]:>10.2f}" for f in FAMILIES)
        t = u["tessera"]
        seg = "".join(f"{p:>8.2f}" for p in t["segment_power_dbm"])
        print(f"{pos:>20} {u['sionna_dbm']:>8.2f} {u['tessera_dbm']:>8.2f} {u['diff_db']:>+6.2f} "
              f"|{fam} | {t['wall_power_dbm']:>8.2f}{seg}")


def append_csv(path, result):
    new = not Path(path).exists()
    with open(path, "a", newline="") as f:
        w = csv.writer(f)
        if new:
            w.writerow(["pose", "user_x", "user_y", "user_z", "sionna_dbm", "tessera_dbm",
                        "diff_db"] + ["sionna_" + f.replace("-", "_") for f in FAMILIES])
        for u in result["users"]:
            w.writerow([result["pose"], *(round(c, 3) for c in u["position"])]
                       + [f"{u[k]:.2f}" for k in ("sionna_dbm", "tessera_dbm", "diff_db")]
                       + [f"{u['sionna_family_dbm'][f]:.2f}" for f in FAMILIES])


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--tessera", required=True, help="the tessera-sim binary")
    ap.add_argument("--scenario", default="conference-2ue")
    pose = ap.add_mutually_exclusive_group(required=True)
    pose.add_argument("--focus", help='focal points "X,Y[,Z];...", one per segment or one')
    pose.add_argument("--rest", action="store_true", help="tiles at rest angles")
    pose.add_argument("--no-reflectors", action="store_true", help="no tiles: wall paths only")
    ap.add_argument("--users", required=True,
                    help='"X,Y[,Z];..." (Z: the user height; --users=-1,2 when it starts with -)')
    ap.add_argument("--out", required=True, help="folder for the scene (and comparison.json)")
    ap.add_argument("--samples", type=float, default=1e6, help="PathSolver samples per source")
    ap.add_argument("--json", action="store_true", help="write OUT/comparison.json")
    ap.add_argument("--csv", help="append one row per user to this CSV")
    ap.add_argument("--label", help='pose name in CSV and JSON (default "focus ..." or "rest")')
    args = ap.parse_args()
    args.samples = int(args.samples)
    result = compare(args)
    print_table(result)
    if args.json:
        (Path(args.out) / "comparison.json").write_text(json.dumps(result, indent=1))
    if args.csv:
        append_csv(args.csv, result)


if __name__ == "__main__":
    main()
