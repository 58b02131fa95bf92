#!/usr/bin/env bash
# Speed of handme against the PyBullet and MuJoCo peers in ONE run on this machine, interleaved
# (peer, handme, peer, handme...) because shared machines are noisy. Prints one JSON line per
# measurement; compare the best of each (tools/perf-summary.py FILE prints the table).
# Needs `pip install pybullet mujoco` and ../shared/peers.
# Usage: [HANDME_BIN=...] [HANDME_BASE_BIN=...] tools/perf-vs-peers.sh [ROUNDS]
set -euo pipefail
cd "$(dirname "$0")/.."
rounds="${1:-2}"
peers=../shared/peers
[ -n "${HANDME_BIN:-}" ] || cargo build --release --quiet
# Honour CARGO_TARGET_DIR (a shared build cache) like cargo does; HANDME_BIN overrides both
# (e.g. a saved baseline binary to compare against in the same run).
bin="${HANDME_BIN:-${CARGO_TARGET_DIR:-target}/release/handme}"
for i in $(seq "$rounds"); do
  echo "{\"round\": $i, \"who\": \"pybullet\", \"result\": $(python "$peers/pybullet_scene.py" --frames 5)}"
  echo "{\"round\": $i, \"who\": \"pybullet-egl\", \"result\": $(python "$peers/pybullet_scene.py" --frames 5 --egl | grep "^{\"peer")}"
  # The same peer with glibc's malloc told to keep freed memory (what jemalloc does for handme,
  # see src/main.rs), so the allocator is not what the ratio measures.
  echo "{\"round\": $i, \"who\": \"pybullet-egl-kept-malloc\", \"result\": $(MALLOC_MMAP_THRESHOLD_=67108864 MALLOC_TRIM_THRESHOLD_=268435456 python "$peers/pybullet_scene.py" --frames 5 --egl | grep "^{\"peer")}"
  echo "{\"round\": $i, \"who\": \"mujoco\", \"result\": $(MUJOCO_GL=egl python "$peers/mujoco_scene.py")}"
  # Like for like with objects awake: MuJoCo never sleeps; PyBullet with sleeping disabled on
  # every body (tools/pybullet-awake.py); handme's physics_awake_steps_per_s has sleeping off.
  echo "{\"round\": $i, \"who\": \"pybullet-awake\", \"result\": $(python tools/pybullet-awake.py "$peers/pybullet_scene.py" --frames 1)}"
  # handme's procedural objects (--proxies); the bundled YCB scans are the default, below.
  echo "{\"round\": $i, \"who\": \"handme\", \"result\": $("$bin" perf --json --episodes 0 --proxies)}"
  # Like for like: PyBullet renders without MSAA, and the peers draw the real YCB meshes.
  echo "{\"round\": $i, \"who\": \"handme-msaa1\", \"result\": $("$bin" perf --json --episodes 0 --msaa 1 --proxies)}"
  # An earlier build side by side (e.g. the commit before a speed change), when given.
  if [ -n "${HANDME_BASE_BIN:-}" ]; then
    echo "{\"round\": $i, \"who\": \"base\", \"result\": $("$HANDME_BASE_BIN" perf --json --episodes 0)}"
    echo "{\"round\": $i, \"who\": \"base-msaa1\", \"result\": $("$HANDME_BASE_BIN" perf --json --episodes 0 --msaa 1)}"
  fi
  scans=(perf --json --episodes 0)
  echo "{\"round\": $i, \"who\": \"handme-scans\", \"result\": $("$bin" "${scans[@]}" 2>/dev/null)}"
  echo "{\"round\": $i, \"who\": \"handme-scans-msaa1\", \"result\": $("$bin" "${scans[@]}" --msaa 1 2>/dev/null)}"
  # The scans as loaded (no level of detail), as every build before eb7e24b drew them.
  echo "{\"round\": $i, \"who\": \"handme-scans-exact\", \"result\": $("$bin" "${scans[@]}" --lod-error-mm 0 2>/dev/null)}"
  echo "{\"round\": $i, \"who\": \"handme-scans-exact-msaa1\", \"result\": $("$bin" "${scans[@]}" --lod-error-mm 0 --msaa 1 2>/dev/null)}"
done
