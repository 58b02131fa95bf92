#!/usr/bin/env bash
# Speed of a build against a saved baseline build (e.g. the previous main) and the MuJoCo
# peer's physics, in ONE run, interleaved (peer, base, build, peer, base, build...), because
# shared machines are noisy: `handme perf --json` with whole benchmark episodes of the
# reference scene (episodes_per_s, sim_to_wall), physics at rest, awake and during a grasp,
# and the crop views. Prints one JSON line per measurement.
# Needs `pip install mujoco` and ../shared/peers (skipped, with a note, when either is missing).
# Usage: HANDME_BASE_BIN=... [HANDME_BIN=...] [EPISODES=8] tools/perf-vs-base.sh [ROUNDS]
set -euo pipefail
cd "$(dirname "$0")/.."
rounds="${1:-3}"
episodes="${EPISODES:-8}"
base="${HANDME_BASE_BIN:?set HANDME_BASE_BIN to the baseline handme binary}"
[ -n "${HANDME_BIN:-}" ] || cargo build --release --quiet
bin="${HANDME_BIN:-${CARGO_TARGET_DIR:-target}/release/handme}"
peer=../shared/peers/mujoco_scene.py
python="${PYTHON:-python}"
have_peer=true
if [ ! -f "$peer" ] || ! "$python" -c "import mujoco" 2>/dev/null; then
  echo "perf-vs-base: no MuJoCo peer ($peer, python module mujoco): its rows are skipped" >&2
  have_peer=false
fi
for i in $(seq "$rounds"); do
  if $have_peer; then
    echo "{\"round\": $i, \"who\": \"mujoco\", \"result\": $(MUJOCO_GL=egl "$python" "$peer" --no-render)}"
  fi
  echo "{\"round\": $i, \"who\": \"base\", \"result\": $("$base" perf --json --episodes "$episodes" --frames 3 2>/dev/null)}"
  echo "{\"round\": $i, \"who\": \"handme\", \"result\": $("$bin" perf --json --episodes "$episodes" --frames 3 2>/dev/null)}"
done
