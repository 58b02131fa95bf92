#!/usr/bin/env python3
"""Summarises the JSON lines of tools/perf-vs-peers.sh: the best of the rounds for each
measurement (render frames/s, handme's frames/s with nothing drawn, crops/s, physics
steps/s at rest, awake and during the grasp; a peer's awake row, e.g. pybullet-awake, shows its
steps/s under physics), every round's frames/s, and the render ratio against PyBullet's EGL renderer (as
shipped, and with glibc's malloc keeping freed memory when that row was measured).

Usage: tools/perf-vs-peers.sh 3 > perf.jsonl; tools/perf-summary.py perf.jsonl
"""

import json
import sys


def main(path):
    order, rounds, best = [], {}, {}
    with open(path) as f:
        for n, line in enumerate(f, 1):
            line = line.strip()
            if not line:
                continue
            try:
                row = json.loads(line)
                who, result = row["who"], row["result"]
            except (ValueError, KeyError, TypeError) as e:
                sys.exit(f"{path}:{n}: not a perf-vs-peers line ({e}): {line[:80]}")
            fps = result.get("frames_per_s", result.get("render_fps"))
            if who not in best:
                order.append(who)
                best[who], rounds[who] = {}, []
            rounds[who].append(fps)
            for key, value in (
                ("fps", fps),
                ("empty", result.get("render_empty_fps")),
                ("crops", result.get("crops_per_s")),
                ("physics", result.get("physics_steps_per_s")),
                ("awake", result.get("physics_awake_steps_per_s")),
                ("grasp", result.get("physics_grasp_steps_per_s")),
            ):
                if value is not None:
                    best[who][key] = max(best[who].get(key, 0.0), value)
    egl = best.get("pybullet-egl", {}).get("fps")
    kept = best.get("pybullet-egl-kept-malloc", {}).get("fps")
    print("| who | frames/s (best) | rounds | nothing drawn, frames/s | crops/s | physics steps/s | awake steps/s | during the grasp | vs PyBullet EGL | vs EGL, kept malloc |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for who in order:
        b = best[who]
        fps = b.get("fps")
        ratio = lambda ref: f"{fps / ref:.2f}x" if fps and ref else "-"
        crops = f"{b['crops']:.1f}" if "crops" in b else "-"
        empty = f"{b['empty']:.1f}" if "empty" in b else "-"
        physics = f"{b['physics']:,.0f}" if "physics" in b else "-"
        awake = f"{b['awake']:,.0f}" if "awake" in b else "-"
        grasp = f"{b['grasp']:,.0f}" if "grasp" in b else "-"
        each = ", ".join("-" if v is None else f"{v:.1f}" for v in rounds[who])
        shown = "-" if fps is None else f"{fps:.1f}"
        print(f"| {who} | {shown} | {each} | {empty} | {crops} | {physics} | {awake} | {grasp} | {ratio(egl)} | {ratio(kept)} |")


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    main(sys.argv[1])
