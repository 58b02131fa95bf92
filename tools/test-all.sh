#!/usr/bin/env bash
# The tests: the Rust tests, then the Python package's (python/tests/) in a virtual
# environment. README's test command; CI (.ci/run) runs exactly this.
#
# `cargo test --workspace` builds with the Python module's crate in the graph, so the
# dependencies get the features that module needs (PyO3's macros want more of syn): the
# extension is then built by `maturin develop` in the same dev profile and target folder
# without building any dependency a second time.
#
# HANDME_VENV names the virtual environment (default: python-venv in the target folder).
# `--rust-only` runs the Rust tests alone, `--python-only` the Python part alone (after a
# `cargo test --workspace` has built the dependencies).
set -euo pipefail
cd "$(dirname "$0")/.."
part="${1:-all}"
case "$part" in
  all | --rust-only | --python-only) ;;
  *) echo "tools/test-all.sh: unknown argument $part: expected --rust-only or --python-only" >&2; exit 1 ;;
esac

# The test processes create renderers too: without a runtime folder libwayland-client (which
# the Vulkan stack probes) prints "error: XDG_RUNTIME_DIR is invalid or not set" into the log
# for every one. The handme binary makes its own (src/cli/runtime_dir.rs); the tests get one
# here, private and removed at the end.
case "${XDG_RUNTIME_DIR:-}" in
  /*) ;;
  *)
    XDG_RUNTIME_DIR="$(mktemp -d)"
    chmod 700 "$XDG_RUNTIME_DIR"
    export XDG_RUNTIME_DIR
    trap 'rm -rf "$XDG_RUNTIME_DIR"' EXIT
    ;;
esac

if [ "$part" != --python-only ]; then
  cargo test --workspace
fi
if [ "$part" = --rust-only ]; then
  exit 0
fi
target="${CARGO_TARGET_DIR:-target}"
venv="${HANDME_VENV:-$target/python-venv}"
start=$(date +%s)
if [ ! -x "$venv/bin/python" ]; then
  python3 -m venv "$venv"
fi
"$venv/bin/python" -m pip install --quiet --disable-pip-version-check \
  "maturin>=1.9,<2" "gymnasium>=1.0" "numpy>=1.22" "pytest>=7"
venv_abs="$(cd "$venv" && pwd)"
# maturin develop: the dev profile (as cargo test), CARGO_TARGET_DIR (as cargo test).
(cd python && VIRTUAL_ENV="$venv_abs" PATH="$venv_abs/bin:$PATH" maturin develop --quiet)
"$venv/bin/python" -m pytest -q python/tests
echo "test-all: the Python part took $(( $(date +%s) - start )) s" >&2
