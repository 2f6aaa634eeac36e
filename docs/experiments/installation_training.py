"""Does training in rooms as built help? The conference-2ue allocator trained with the
shipped config and `--installation hobby` (every episode of every environment draws a new
hobby room: servo offsets, gains and backlash, panel poses, AP, walls), 3 training seeds,
evaluated in the three hobby rooms of the loss study (`--installation hobby
--installation-seed 1|2|3`, eval seeds 0, 1, 2, PO tiles, 300 ticks with servo dynamics)
and in the ideal room, against the shipped policy and the heuristic in the same rooms
(from docs/tolerances.json, the loss study's cells).

The three seeds train at once. Runs go to docs/experiments/installation_training/seedN.
Resumable: a seed whose folder has `wall_time_s.txt` is not retrained, one with a
checkpoint resumes, an evaluation whose `eval.json` exists is not rerun.

    cargo build --release -p tessera-trainer
    nohup python3 docs/experiments/installation_training.py target/release/tessera-train \
        > docs/experiments/installation_training.csv 2> installation_training.log &
"""
import json, os, statistics, subprocess, sys
TRAIN = sys.argv[1] if len(sys.argv) > 1 else "target/release/tessera-train"
ROOT = "docs/experiments/installation_training"
RUN = ROOT + "/seed%d"
SEEDS = [1, 2, 3]
ROOMS = [0, 1, 2, 3]  # 0: the ideal room; 1-3: the loss study's hobby draws
STUDY = "docs/tolerances.json"


def training(seed):
    """The seed's training process (all seeds train at once), or None when trained."""
    out = RUN % seed
    if os.path.exists(out + "/wall_time_s.txt"):
        return None
    if os.path.isdir(out + "/checkpoint"):
        argv = ["train", "--config", out + "/args.toml", "--resume", "--quiet"]
    else:
        argv = ["train", "--config", "trainer/policies/conference-2ue.toml",
                "--installation", "hobby", "--seed", str(seed), "--out", out, "--quiet"]
    return subprocess.Popen([TRAIN] + argv, stdout=sys.stderr)


def evaluated(seed, room):
    """The mean RSSI of the trained seed in `room` (0: ideal), dBm."""
    out = RUN % seed + ("/eval" if room == 0 else "/eval_hobby%d" % room)
    if not os.path.exists(out + "/eval.json"):
        installation = ["--installation=ideal"] if room == 0 else [
            "--installation=hobby", "--installation-seed=%d" % room]
        subprocess.run([TRAIN, "eval", "--run", RUN % seed, "--compare=", "--seeds=0,1,2",
                        "--tile-model=po", "--out=" + out] + installation,
                       check=True, stdout=sys.stderr)
    rows = json.load(open(out + "/eval.json"))
    return statistics.mean(r["mean_rssi_dbm"] for r in rows if r["method"] == "allocator")


def study(method, room):
    """The loss study's mean RSSI of `method` in `room` over eval seeds 0-2, dBm."""
    cells = json.load(open(STUDY))["cells"]
    error, draw = ("ideal", 0) if room == 0 else ("hobby", room)
    values = [c["mean_rssi_dbm"] for c in cells if c["scenario"] == "conference-2ue"
              and c["method"] == method and c["error"] == error
              and c["installation_seed"] == draw]
    return statistics.mean(values) if len(values) == 3 else float("nan")


for p in [training(s) for s in SEEDS]:
    if p is not None and p.wait() != 0:
        sys.exit("training failed (rerun to resume from the last checkpoint)")
print("room,trained_in_hobby_rooms_dbm,trained_std_db,shipped_policy_dbm,heuristic_dbm")
for room in ROOMS:
    trained = [evaluated(s, room) for s in SEEDS]
    name = "ideal" if room == 0 else "hobby%d" % room
    print("%s,%.2f,%.2f,%.2f,%.2f" % (name, statistics.mean(trained), statistics.stdev(trained),
                                       study("policy", room), study("heuristic", room)))
