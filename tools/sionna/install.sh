#!/usr/bin/env bash
# Installs Sionna RT for CPU (Dr.Jit's LLVM backend) on Debian 12, as root: LLVM 19 from
# Debian (LLVM 14, the default, aborts with "Cannot select ... fmaximum") and a venv.
#
#   tools/sionna/install.sh [VENV]     (VENV defaults to /work/sionna-venv)
set -euo pipefail
venv=${1:-/work/sionna-venv}
apt-get update
apt-get install -y libllvm19 python3-venv  # python3-venv: for Debian's own python3
python3 -m venv "$venv"
"$venv/bin/pip" install "sionna-rt==2.2.0"  # the version the baseline was measured with
DRJIT_LIBLLVM_PATH=$(dpkg -L libllvm19 | grep 'libLLVM\.so\.19') \
    "$venv/bin/python" -c 'import mitsuba as mi, sionna.rt as rt; print("sionna-rt", rt.__version__, mi.variant())'
