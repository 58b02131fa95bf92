#!/usr/bin/env bash
# Trains each training config on several class splits and evaluates it, so that a config is
# compared on more than the bundled model's one split (15 held-out classes: one split's
# figure moves by several points with the luck of which classes are held out).
# Usage: tools/cross-split.sh OUT CONFIG.json...   (SPLITS="1 2 3" by default)
# Writes OUT/<config>-s<N>/ (the model, eval-unseen.json, eval-unseen-nouns.json) and prints
# one line per run and a table. Set HANDME_BIN to a built binary (else a release build) and
# HANDME_CACHE to share the rendered crops between runs.
set -euo pipefail
cd "$(dirname "$0")/.."
[ "$#" -ge 2 ] || { echo "usage: $0 OUT CONFIG.json..." >&2; exit 1; }
out="$1"; shift
splits="${SPLITS:-1 2 3}"
[ -n "${HANDME_BIN:-}" ] || cargo build --release --quiet
bin="${HANDME_BIN:-${CARGO_TARGET_DIR:-target}/release/handme}"
mkdir -p "$out"
for s in $splits; do
  for cfg in "$@"; do
    name="$(basename "$cfg" .json)"
    dir="$out/$name-s$s"
    if [ ! -f "$dir/eval-unseen-nouns.json" ]; then
      mkdir -p "$dir.cfg"
      python3 -c 'import json,sys; c=json.load(open(sys.argv[1])); c["split_seed"]=int(sys.argv[2]); json.dump(c,open(sys.argv[3],"w"),indent=2)' \
        "$cfg" "$s" "$dir.cfg/train.json"
      "$bin" train --config "$dir.cfg/train.json" --out "$dir" --json > "$dir.cfg/train-summary.json"
      for split in unseen unseen-nouns; do
        "$bin" eval --model "$dir" --split "$split" --runs 5 --json > "$dir/eval-$split.json.tmp"
        mv "$dir/eval-$split.json.tmp" "$dir/eval-$split.json"
      done
    fi
    python3 -c 'import json,sys; d=sys.argv[1]; r=[json.load(open(f"{d}/eval-{s}.json")) for s in ("unseen","unseen-nouns")]; print(json.dumps({"run":d,"unseen_top1":r[0]["top1"],"unseen_top1_se":r[0]["top1_se"],"nouns_top1":r[1]["top1"],"nouns_top1_se":r[1]["top1_se"]}))' "$dir"
  done
done
# Mean over the splits, per config (each split's figure is itself a mean of 5 eval runs).
python3 - "$out" "$splits" "$@" <<'PY'
import json, os, statistics as st, sys
out, splits, cfgs = sys.argv[1], sys.argv[2].split(), sys.argv[3:]
print("config | splits | unseen top-1 per split | mean | unseen-nouns top-1 per split | mean")
for cfg in cfgs:
    name = os.path.basename(cfg)[: -len(".json")]
    u, n = [], []
    for s in splits:
        d = f"{out}/{name}-s{s}"
        u.append(100 * json.load(open(f"{d}/eval-unseen.json"))["top1"])
        n.append(100 * json.load(open(f"{d}/eval-unseen-nouns.json"))["top1"])
    f = lambda xs: " / ".join(f"{x:.1f}" for x in xs)
    print(f"{name} | {' '.join(splits)} | {f(u)} | {st.mean(u):.1f} | {f(n)} | {st.mean(n):.1f}")
PY
