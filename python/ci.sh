#!/usr/bin/env bash
# The Python package's tests: a virtualenv with maturin, numpy, gymnasium and pytest from
# PyPI, the extension built into it (`maturin develop --release`), then pytest. `.ci/run`
# calls it after the Rust tests; it also runs alone (`bash python/ci.sh`).
#
# WHOLEARM_VENV picks the virtualenv (default target/venv: kept between runs, so a second
# run only rebuilds what changed); PYTHON the interpreter that creates it.
set -euo pipefail
cd "$(dirname "$0")/.."
venv="${WHOLEARM_VENV:-target/venv}"
python="${PYTHON:-$(command -v python3.11 || command -v python3)}"
t0=$(date +%s)
if [ ! -x "$venv/bin/python" ]; then
    "$python" -m venv "$venv"
fi
venv="$(cd "$venv" && pwd)"
"$venv/bin/python" -m pip install -q --disable-pip-version-check maturin numpy gymnasium pytest
# The Rust programs the parity tests compare with (built already by `cargo test`).
cargo build -q -p wholearm --example hand_policy
cargo build -q -p wholearm-cli --bin wholearm
(cd python && VIRTUAL_ENV="$venv" PATH="$venv/bin:$PATH" maturin develop --release -q)
WHOLEARM_BIN_DIR=target/debug WHOLEARM_REQUIRE_BINS=1 \
    "$venv/bin/python" -m pytest python/tests -q -p no:cacheprovider
echo "python/ci.sh: $(( $(date +%s) - t0 )) s"
