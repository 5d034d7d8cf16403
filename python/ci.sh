#!/usr/bin/env bash
# The Python package's tests: a virtualenv with maturin, numpy, gymnasium, pytest and
# ray[tune] from PyPI, the extension built into it (`maturin develop --release`), then
# pytest. `.ci/run` calls it after the Rust tests; it also runs alone (`bash python/ci.sh`).
#
# WHOLEARM_VENV picks the virtualenv (default target/venv: kept between runs, so a second
# run only rebuilds what changed); PYTHON the interpreter that creates it (3.11 or
# newer); WHOLEARM_RAY=0 leaves Ray out (its tests then skip, saying why).
set -euo pipefail
cd "$(dirname "$0")/.."
venv="${WHOLEARM_VENV:-target/venv}"
python="${PYTHON:-$(command -v python3.11 || command -v python3)}"
t0=$(date +%s)
if [ ! -x "$venv/bin/python" ]; then
    "$python" -m venv "$venv"
fi
venv="$(cd "$venv" && pwd)"
packages=(maturin numpy gymnasium pytest)
if [ "${WHOLEARM_RAY:-1}" != 0 ]; then
    packages+=("ray[tune]")
fi
"$venv/bin/python" -m pip install -q --disable-pip-version-check "${packages[@]}"
t1=$(date +%s)
# The Rust programs the parity tests compare with (target/debug/wholearm and
# target/debug/examples/hand_policy). The same packages and targets as `.ci/run`'s
# `cargo test`, so after it this only copies the binaries into place (other package
# sets resolve other features and rebuild much of the tree).
cargo build --workspace --exclude wholearm-py --all-targets -q
t2=$(date +%s)
(cd python && VIRTUAL_ENV="$venv" PATH="$venv/bin:$PATH" maturin develop --release -q)
t3=$(date +%s)
WHOLEARM_BIN_DIR=target/debug WHOLEARM_REQUIRE_BINS=1 \
    "$venv/bin/python" -m pytest python/tests -q -p no:cacheprovider
t4=$(date +%s)
echo "python/ci.sh: $((t4 - t0)) s (pip $((t1 - t0)) s, cargo $((t2 - t1)) s," \
    "extension $((t3 - t2)) s, pytest $((t4 - t3)) s)"
