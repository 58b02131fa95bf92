#!/usr/bin/env bash
# Trains each training config on several class splits (the verb-stratified procedure of
# `handme split --seed N`; seed 1 is the official split, objects/splits/v1.toml) and
# evaluates each model, so that a config is judged by its mean over splits, with the
# standard error over splits (the largest variance), not by one split's luck.
#
# Usage: tools/cross-split.sh OUT CONFIG.json...     (SPLITS="1 2 3 4 5" by default)
#
# Per split and config it writes OUT/<config>-s<N>/: the model, eval-val.json (the validation
# classes: the figure to choose configs by), and, unless VAL_ONLY=1, eval-test-unseen.json,
# eval-test-unseen-nouns.json and eval-test-ycb.json (the test classes: evaluated once per
# frozen config; ycb is null where fewer than 5 test classes have a scan). Then it writes
# OUT/cross-split.json (per-split rows, mean and standard error over splits per config and
# measure) and prints it as a table. Set HANDME_BIN to a built binary (else a release build),
# HANDME_CACHE to share rendered crops, RUNS for the eval runs per split (default 5).
set -euo pipefail
cd "$(dirname "$0")/.."
[ "$#" -ge 2 ] || { echo "usage: $0 OUT CONFIG.json..." >&2; exit 1; }
out="$1"; shift
splits="${SPLITS:-1 2 3 4 5}"
runs="${RUNS:-5}"
val_only="${VAL_ONLY:-0}"
[ -n "${HANDME_BIN:-}" ] || cargo build --release --quiet
bin="${HANDME_BIN:-${CARGO_TARGET_DIR:-target}/release/handme}"
mkdir -p "$out"

# eval NAME ARGS...: writes $dir/eval-NAME.json atomically; "null" when the split has too few
# classes for the measure (exit 1 from handme with that message).
run_eval() {
  local name="$1"; shift
  local f="$dir/eval-$name.json"
  [ -f "$f" ] && return 0
  if "$bin" eval --model "$dir" --runs "$runs" "$@" --json > "$f.tmp" 2> "$f.err"; then
    mv "$f.tmp" "$f"
  elif grep -q -e "need 5 for 5-candidate tasks" -e "needs real assets" "$f.err"; then
    echo null > "$f"; rm -f "$f.tmp"
  else
    cat "$f.err" >&2; exit 1
  fi
  rm -f "$f.err"
}

for s in $splits; do
  for cfg in "$@"; do
    name="$(basename "$cfg" .json)"
    dir="$out/$name-s$s"
    if [ ! -f "$dir/summary.json" ]; then
      mkdir -p "$dir.cfg"
      python3 -c 'import json,sys; c=json.load(open(sys.argv[1])); c["split_seed"]=int(sys.argv[2]); json.dump(c,open(sys.argv[3],"w"),indent=2)' \
        "$cfg" "$s" "$dir.cfg/train.json"
      "$bin" train --config "$dir.cfg/train.json" --out "$dir" --json > "$dir.cfg/train-summary.json"
    fi
    run_eval val --split unseen --side val
    if [ "$val_only" != 1 ]; then
      run_eval test-unseen --split unseen --side test
      run_eval test-unseen-nouns --split unseen-nouns --side test
      run_eval test-ycb --split ycb --side test
    fi
    echo "done: $dir" >&2
  done
done

python3 - "$out" "$splits" "$val_only" "$@" <<'PY'
import json, math, os, sys
out, splits, val_only, cfgs = sys.argv[1], sys.argv[2].split(), sys.argv[3] == "1", sys.argv[4:]
measures = ["val"] + ([] if val_only else ["test-unseen", "test-unseen-nouns", "test-ycb"])
def stats(xs):
    xs = [x for x in xs if x is not None]
    if not xs:
        return {"n": 0, "mean": None, "se": None}
    m = sum(xs) / len(xs)
    se = math.sqrt(sum((x - m) ** 2 for x in xs) / (len(xs) - 1) / len(xs)) if len(xs) > 1 else 0.0
    return {"n": len(xs), "mean": m, "se": se}
result = {"splits": [int(s) for s in splits], "configs": {}}
for cfg in cfgs:
    name = os.path.basename(cfg)[: -len(".json")]
    rows = []
    for s in splits:
        d = f"{out}/{name}-s{s}"
        row = {"split_seed": int(s)}
        for m in measures:
            r = json.load(open(f"{d}/eval-{m}.json"))
            row[m] = None if r is None else {"top1": r["top1"], "top1_se_runs": r["top1_se"],
                                             "top2": r["top2"], "tasks": r["tasks"],
                                             "classes": len(r["classes"])}
        rows.append(row)
    summary = {}
    for m in measures:
        for k in ("top1", "top2"):
            summary[f"{m}_{k}"] = stats([r[m][k] if r[m] else None for r in rows])
    result["configs"][name] = {"per_split": rows, "over_splits": summary}
json.dump(result, open(f"{out}/cross-split.json", "w"), indent=2)
def cell(v):
    return "-" if v is None else f"{100 * v['top1']:.1f}"
def ms(st):
    return "-" if st["mean"] is None else f"{100 * st['mean']:.1f} ± {100 * st['se']:.1f} (n={st['n']})"
print("top-1 per split (%); last column: mean ± standard error over splits")
for name, c in result["configs"].items():
    for m in measures:
        cells = " | ".join(cell(r[m]) for r in c["per_split"])
        print(f"{name} | {m} | {cells} | {ms(c['over_splits'][m + '_top1'])}")
    for m in measures:
        print(f"{name} | {m} top-2 | {ms(c['over_splits'][m + '_top2'])}")
print(f"written: {out}/cross-split.json")
PY
