#!/usr/bin/env bash
# The README's test command: the Rust tests, then the Python package's tests.
#
# 1. `cargo test --release` (extra arguments go to cargo, e.g. `--locked`);
# 2. a virtual environment .venv (created with python3 ≥ 3.11 if missing) with the pinned test
#    requirements (crates/py/requirements-test.txt) and the package built from source with its
#    policy feature (`pip install ./crates/py -C maturin.build-args="--features policy"`), which
#    reuses the release artifacts of step 1 in target/ (burn is not compiled twice);
#    and marl-eval without its dependencies (crates/py/requirements-marl-eval.txt: its
#    DiagnoseData checks `evagen table --json`);
# 3. pytest over crates/py/tests, which trains its short runs with target/release/evagen.
set -euo pipefail
cd "$(dirname "$0")/.."

echo "== cargo test --release $*"
cargo test --release "$@"
cargo build --release "$@" -p evagen-cli

echo "== Python package (.venv)"
python3 -c 'import sys; sys.exit(sys.version_info < (3, 11))' || {
    echo "python3 must be Python 3.11 or newer (found $(python3 --version))" >&2
    exit 1
}
[ -x .venv/bin/python ] || python3 -m venv .venv
.venv/bin/python -m pip install --quiet -r crates/py/requirements-test.txt
.venv/bin/python -m pip install --quiet --no-deps -r crates/py/requirements-marl-eval.txt
PATH="$PWD/.venv/bin:$PATH" .venv/bin/python -m pip install --quiet --no-build-isolation --force-reinstall --no-deps \
    ./crates/py -C maturin.build-args="--features policy --locked"

echo "== pytest crates/py/tests"
EVAGEN_BIN="$PWD/target/release/evagen" .venv/bin/python -m pytest crates/py/tests -q -p no:cacheprovider
