#!/usr/bin/env bash
# The fixed comparison suite on conference-2ue: four tile poses × the same 12 users,
# Sionna RT against tessera-sim power --tile-model go. Writes OUT/suite.csv and, per pose,
# OUT/<pose>/ (scene, comparison.json); prints each pose's table and the worst |diff|.
#
#   tools/sionna/cases.sh TESSERA_SIM [OUT]     (OUT defaults to ./sionna-suite)
#
# PY overrides the interpreter (default /work/sionna-venv/bin/python).
set -euo pipefail
tessera=${1:?usage: cases.sh TESSERA_SIM [OUT]}
out=${2:-sionna-suite}
py=${PY:-/work/sionna-venv/bin/python}
here=$(cd "$(dirname "$0")" && pwd)

# Inner room x in (-4.9, 4.9), y in (-7.8, 7.4); corridors x in (5.1, 8.1) on either
# side; the AP's hall north of the partition (y > 7.6). Users at 1.5 m.
users="1,-2;1.5,-1.5;0.3,-2.6"   # at and near the focus (1,-2)
users+=";-2,1"                   # the defocused pose's second focal point
users+=";-3,-4.5;3.5,2.5;-3.5,3.5;3.5,-5.5"  # across the room, >= 3 m from (1,-2)
users+=";6.5,0;-6.5,-3;6.5,6;2,9"  # east and west corridors, east opening, AP hall

mkdir -p "$out"
rm -f "$out/suite.csv"
run() {
    local label=$1
    shift
    "$py" "$here/compare.py" --tessera "$tessera" --users "$users" --out "$out/$label" \
        --label "$label" --json --csv "$out/suite.csv" "$@"
    echo
}
run focused --focus "1,-2"
run defocused --focus "1,-2;1,-2;-2,1;-2,1"
run rest --rest
run no-reflectors --no-reflectors

"$py" - "$out/suite.csv" <<'EOF'
import csv, sys
rows = list(csv.DictReader(open(sys.argv[1])))
worst = max(rows, key=lambda r: abs(float(r["diff_db"])))
over = sum(abs(float(r["diff_db"])) > 0.5 for r in rows)
print(f"{sys.argv[1]}: {len(rows)} cases, {over} differ by more than 0.5 dB; worst |diff| "
      f"{abs(float(worst['diff_db'])):.2f} dB ({worst['pose']}, user {worst['user_x']}, "
      f"{worst['user_y']}, {worst['user_z']})")
EOF
