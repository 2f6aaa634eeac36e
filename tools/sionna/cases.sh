#!/usr/bin/env bash
# The comparison suite on conference-2ue: four tile poses × the same users, Sionna RT
# against tessera-sim power --tile-model go. Writes OUT/suite.csv and, per pose,
# OUT/<pose>/ (scene, comparison.json); prints each pose's table and a summary of |diff|.
#
#   tools/sionna/cases.sh TESSERA_SIM [OUT]                       (OUT: ./sionna-suite)
#   tools/sionna/cases.sh TESSERA_SIM OUT --random N [--seed S]   (S: 1)
#
# The fixed suite has 12 hand-picked users; --random draws N users uniformly over the free
# space (random_users.py), writes OUT/random.csv instead and runs Sionna on 12 users at a
# time (memory), in OUT/<pose>/users-<first index>/.
# PY overrides the interpreter (default /work/sionna-venv/bin/python).
set -euo pipefail
usage="usage: cases.sh TESSERA_SIM [OUT] | cases.sh TESSERA_SIM OUT --random N [--seed S]"
tessera=${1:?$usage}
out=${2:-sionna-suite}
shift $(($# < 2 ? $# : 2))
random= seed=1
while (($#)); do
    case $1 in
        --random) random=${2:?$usage}; shift 2 ;;
        --seed) seed=${2:?$usage}; shift 2 ;;
        *) echo "$usage" >&2; exit 2 ;;
    esac
done
py=${PY:-/work/sionna-venv/bin/python}
here=$(cd "$(dirname "$0")" && pwd)
batch=12

mkdir -p "$out"
if [[ $random ]]; then
    users=$("$py" "$here/random_users.py" "$random" --seed "$seed" --tessera "$tessera")
    csv=$out/random.csv
else
    # Inner room x in (-4.9, 4.9), y in (-7.8, 7.4); corridors x in (5.1, 8.1) on either
    # side; the AP's hall north of the partition (y > 7.6). Users at 1.5 m.
    users="1,-2;1.5,-1.5;0.3,-2.6"   # at and near the focus (1,-2)
    users+=";-2,1"                   # the defocused pose's second focal point
    users+=";-3,-4.5;3.5,2.5;-3.5,3.5;3.5,-5.5"  # across the room, >= 3 m from (1,-2)
    users+=";6.5,0;-6.5,-3;6.5,6;2,9"  # east and west corridors, east opening, AP hall
    csv=$out/suite.csv
fi
IFS=';' read -ra all <<<"$users"
rm -f "$csv"
run() {
    local label=$1 k dir
    shift
    for ((k = 0; k < ${#all[@]}; k += batch)); do
        dir=$out/$label
        if ((${#all[@]} > batch)); then dir+=/users-$k; fi
        "$py" "$here/compare.py" --tessera "$tessera" --users="$(IFS=';'; echo "${all[*]:k:batch}")" \
            --out "$dir" --label "$label" --json --csv "$csv" "$@"
        echo
    done
}
run focused --focus "1,-2"
run defocused --focus "1,-2;1,-2;-2,1;-2,1"
run rest --rest
run no-reflectors --no-reflectors

"$py" - "$csv" <<'PY'
import csv, sys
import numpy as np
rows = list(csv.DictReader(open(sys.argv[1])))
cases = len(rows)
# The claim is about the positions where either side finds a path (both floored: diff 0).
rows = [r for r in rows if max(float(r["sionna_dbm"]), float(r["tessera_dbm"])) > -150]
diff = np.abs([float(r["diff_db"]) for r in rows])
worst = rows[int(diff.argmax())]
p50, p90, p99 = np.percentile(diff, [50, 90, 99])
print(f"{sys.argv[1]}: {cases} cases, {len(rows)} with a path in either; "
      f"{(diff > 0.5).sum()} of those differ by more than 0.5 dB; |diff| 50/90/99th percentile {p50:.2f}/{p90:.2f}/{p99:.2f} dB, "
      f"worst {diff.max():.2f} dB ({worst['pose']}, user {worst['user_x']}, "
      f"{worst['user_y']}, {worst['user_z']})")
PY
