"""The allocator with its focal-point residual pulled toward zero (default: sigma = 0.5 m
with fix tracking; a second argument sets sigma, 0 for exact fixes).

`eval --decompose` of the paper sweep's tracked runs (decompose_localization.csv) found
that the learned allocations, aimed on the held positions, beat the tracked heuristic,
and that the learned focal-point residual gives that back. This trains the same run as
the sweep's `conference-2ue__allocator__n2__sigma0.5__tracked__seed{1,2,3}` (the
conference-2ue config, n = 2, sigma = 0.5 m, fixes tracked, 3,200 episodes) with one
training-only change: every segment actor's loss also pulls its mean toward the
heuristic's aim (`--imitation-iterations 1000 --imitation-coef 10`; with the config's
20 m geometric move that aim is a zero residual, and the weight falls from 10 to 8 over
the 200-iteration run). The image format and the device are unchanged.

The three seeds train at once. Runs go to docs/experiments/residual_pull/seedN (sigma = 0.5 m) or
residual_pull/sigmaS__seedN, and are compared with the sweep's run of the same sigma and
its heuristic (tracked when sigma > 0). Resumable: a seed whose folder has `wall_time_s.txt` is not retrained, one with a
checkpoint resumes, one with `eval/eval.json` is not re-evaluated. Evaluation as the
sweep's (PO tiles, eval seeds 0, 1, 2, 300 ticks with servo dynamics).

    cargo build --release -p tessera-trainer
    nohup python3 docs/experiments/residual_pull.py target/release/tessera-train \
        > docs/experiments/residual_pull.csv 2> /tmp/residual_pull.log &
    nohup python3 docs/experiments/residual_pull.py target/release/tessera-train 0 \
        > docs/experiments/residual_pull_sigma0.csv 2> /tmp/residual_pull.log &
"""
import json, os, statistics, subprocess, sys
TRAIN = sys.argv[1] if len(sys.argv) > 1 else "target/release/tessera-train"
SIGMA = sys.argv[2] if len(sys.argv) > 2 else "0.5"
TRACKED = float(SIGMA) > 0
ROOT = "docs/experiments/residual_pull"
RUN = ROOT + ("/seed%d" if SIGMA == "0.5" else "/sigma" + SIGMA + "__seed%d")
SEEDS = [1, 2, 3]
SWEEP = "docs/sweep/paper/conference-2ue__%s__sigma" + SIGMA + ("__tracked" if TRACKED else "") + "%s"


def mean_rssi(eval_json, method):
    rows = json.load(open(eval_json))
    return statistics.mean(r["mean_rssi_dbm"] for r in rows if r["method"] == method)


def training(seed):
    """The seed's training process (all seeds train at once), or None when trained."""
    out = RUN % seed
    if os.path.exists(out + "/wall_time_s.txt"):
        return None
    if os.path.isdir(out + "/checkpoint"):
        argv = ["train", "--config", out + "/args.toml", "--resume", "--quiet"]
    else:
        argv = ["train", "--config", "trainer/policies/conference-2ue.toml",
                "--reward-exponent", "2", "--loc-sigma", SIGMA,
                "--track-fixes", "true" if TRACKED else "false",
                "--imitation-iterations", "1000", "--imitation-coef", "10",
                "--seed", str(seed), "--out", out, "--quiet"]
    return subprocess.Popen([TRAIN] + argv, stdout=sys.stderr)


def evaluated(seed):
    out = RUN % seed
    if not os.path.exists(out + "/eval/eval.json"):
        subprocess.run([TRAIN, "eval", "--run", out, "--compare=", "--seeds=0,1,2",
                        "--loc-sigma=" + SIGMA, "--tile-model=po", "--out=" + out + "/eval"],
                       check=True, stdout=sys.stderr)
    return mean_rssi(out + "/eval/eval.json", "allocator")


for p in [training(s) for s in SEEDS]:
    if p is not None and p.wait() != 0:
        sys.exit("training failed (rerun to resume from the last checkpoint)")
pulled = [evaluated(s) for s in SEEDS]
sweep = [mean_rssi(SWEEP % ("allocator__n2", "__seed%d" % s) + "/eval/eval.json", "allocator")
         for s in SEEDS]
heuristic = mean_rssi(SWEEP % ("references", "") + "/eval/eval.json", "heuristic")
print("training_seed,residual_pulled_dbm,sweep_allocator_dbm,%s_dbm"
      % ("tracked_heuristic" if TRACKED else "heuristic"))
for s, p, a in zip(SEEDS, pulled, sweep):
    print("%d,%.2f,%.2f,%.2f" % (s, p, a, heuristic))
print("mean,%.2f,%.2f,%.2f" % (statistics.mean(pulled), statistics.mean(sweep), heuristic))
print("std,%.2f,%.2f," % (statistics.stdev(pulled), statistics.stdev(sweep)))
