#!/usr/bin/env python3
"""How the episodes of one evaluation end (docs/RESULTS.md, "Where episodes end"): by the
agent's own stop or by the step budget, whether the stop rule (`eval --stop-rule`) walked the
agent on to another node, and whether the episode succeeded, passed within 3 m of the goal
without succeeding (oracle success only), or missed.

    meta-explore score --data-dir DATA --split val_unseen \
        --predictions EVAL_DIR/val_unseen.none.predictions.json --per-episode SCORES.json
    python3 scripts/diagnose/stop_outcomes.py EVAL_DIR/val_unseen.none.episodes.jsonl SCORES.json

Prints a table of counts and shares. Standard library only.
"""
import collections
import json
import sys


def main(episodes_path, scores_path):
    with open(scores_path) as f:
        scores = {s["instr_id"]: s for s in json.load(f)}
    counts = collections.Counter()
    with open(episodes_path) as f:
        records = [json.loads(line) for line in f if line.strip()]
    for r in records:
        s = scores.get(r["instr_id"])
        if s is None:
            sys.exit(f"{scores_path}: no score for episode {r['instr_id']}")
        ended = "agent's stop" if r["stopped"] else "budget"
        moved = "walked on" if r.get("ended_at") else "stayed"
        outcome = "success" if s["success"] else ("passed the goal" if s["oracle_success"] else "missed")
        counts[(ended, moved, outcome)] += 1
    n = len(records)
    print(f"{n} episodes of {episodes_path}")
    print("| ended by | then | outcome | episodes | share |")
    print("|---|---|---|---:|---:|")
    for k in sorted(counts):
        print(f"| {k[0]} | {k[1]} | {k[2]} | {counts[k]} | {100 * counts[k] / n:.1f}% |")


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    main(sys.argv[1], sys.argv[2])
