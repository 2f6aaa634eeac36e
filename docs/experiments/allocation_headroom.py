"""What a better allocation alone can add to the heuristic under localization error.

Every method below aims like the heuristic (each segment's focal point on its user's
held position, with or without the device's fix tracking) and differs only in the
allocation it picks every T ticks:
  heuristic          the compatibility-greedy rule on the held positions;
  model-allocation   the candidate the tracer scores best as if the users stood at their
                     held positions (what a device with a perfect channel model could pick
                     from what it knows);
  oracle-allocation  the candidate the tracer scores best at the true positions (needs
                     the truth).
Both searches pick the best candidate for the tick they allocate on; the allocation then
stands for T ticks while the users move and the fixes change, so neither bounds every
allocator exactly (at sigma = 3 m held, both fall below the greedy rule).
Conference-2ue, PO tiles, the evaluation protocol (300 ticks, servo dynamics), RSSI pooled
over evaluation seeds 0, 1, 2, ticks and users.

    cargo build --release -p tessera-trainer
    python3 docs/experiments/allocation_headroom.py target/release/tessera-train \
        > docs/experiments/allocation_headroom.csv
"""
import json, statistics, subprocess, sys, tempfile
TRAIN = sys.argv[1] if len(sys.argv) > 1 else "target/release/tessera-train"
METHODS = ["heuristic", "model-allocation", "oracle-allocation"]
print("fixes,sigma_m," + ",".join(m.replace("-", "_") + "_dbm" for m in METHODS)
      + ",model_minus_heuristic_db,oracle_minus_heuristic_db")
for tracked in ["false", "true"]:
    for sigma in ["0", "0.1", "0.3", "0.5", "1", "2", "3"]:
        with tempfile.TemporaryDirectory() as out:
            subprocess.run([TRAIN, "eval", "--scenario", "conference-2ue", "--loc-sigma", sigma,
                            "--track-fixes", tracked, "--compare", ",".join(METHODS),
                            "--seeds", "0,1,2", "--out", out],
                           check=True, capture_output=True)
            rows = json.load(open(out + "/eval.json"))
        mean = {m: statistics.mean(r["mean_rssi_dbm"] for r in rows if r["method"] == m)
                for m in METHODS}
        h = mean["heuristic"]
        print("%s,%s,%s,%.2f,%.2f" % ("tracked" if tracked == "true" else "held", sigma,
              ",".join("%.2f" % mean[m] for m in METHODS),
              mean["model-allocation"] - h, mean["oracle-allocation"] - h))
