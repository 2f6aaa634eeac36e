#!/usr/bin/env bash
# The no_std proof, as CI runs it:
#  1. build the freestanding binary (fails if std/alloc/libc leak into the device crates);
#  2. run it: exit code 0 means every check inside passed;
#  3. it must have no undefined symbols and no dynamic section;
#  4. the negative case (feature leak-std) must FAIL to build, with the std lang-item clash.
set -euo pipefail
cd "$(dirname "$0")"
export CARGO_TARGET_DIR="${NOSTD_TARGET_DIR:-$PWD/target}"
cargo build --release --locked
bin="$CARGO_TARGET_DIR/release/tessera-nostd-proof"
"$bin" || { echo "no_std proof: checks inside the binary failed (exit $?)"; exit 1; }
undefined=$(nm -u "$bin" || true)
[ -z "$undefined" ] || { echo "no_std proof: undefined symbols: $undefined"; exit 1; }
if readelf -d "$bin" 2>/dev/null | grep -q 'Dynamic section'; then
  echo "no_std proof: binary has a dynamic section"; exit 1
fi
log=$(mktemp)
if cargo build --release --locked --features leak-std >"$log" 2>&1; then
  echo "no_std proof: the leak-std negative case built, so the proof cannot catch std"; exit 1
fi
grep -q -E "duplicate lang item|unwinding panics are not supported|global memory allocator" "$log" || {
  echo "no_std proof: leak-std failed for an unexpected reason:"; cat "$log"; exit 1; }
rm -f "$log"
echo "no_std proof: ok (links freestanding, checks pass, std leak is caught)"
