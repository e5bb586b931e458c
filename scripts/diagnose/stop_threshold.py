#!/usr/bin/env python3
"""Sweep `train.stop_threshold` (`eval --stop-threshold`) on R2R from two evaluations of one
agent, without re-running it (docs/RESULTS.md, "The stop threshold").

A greedy agent with a threshold stops at its first decision whose stop probability reaches
it; before that decision it walks exactly as without the threshold. So an episode under any
threshold is a prefix of its `--stop-rule here` trajectory, cut at that decision, or, where no
decision reaches the threshold, the episode as the stop rule ended it. Give the two
evaluations' output folders (same split, policy and checkpoint):

    meta-explore eval ... --split val_seen --exploit none --stop-rule here --out HERE
    meta-explore eval ... --split val_seen --exploit none --stop-rule best_stop --out RULE
    python3 scripts/diagnose/stop_threshold.py DATA HERE RULE val_seen none [0.3,0.2,...]

Prints SR / SPL / TL per threshold (metrics as scripts/reference/r2r_eval.py). `--json`
after the arguments prints the rows as JSON instead. Choose the threshold on val_seen and
report val_unseen with `eval --stop-threshold`. Needs networkx.

Exact for the deterministic policies only: under `random` the episodes of a batch share one
random generator, so an episode that stops earlier changes the others' draws.
"""
import json
import sys

from r2r_episodes import MARGIN, Distances, dedup, instructions, length, load, spl_of, viewpoints

DEFAULT = [0.5, 0.4, 0.3, 0.25, 0.2, 0.15, 0.1]


def cut(record, trajectory, threshold):
    """The trajectory up to the first decision whose stop probability reaches `threshold`."""
    pos = 0
    for i, step in enumerate(record["steps"]):
        try:
            pos = trajectory.index(step["viewpoint"], pos)
        except ValueError:
            sys.exit(f"{record['instr_id']}: decision {i} at {step['viewpoint']} is not on its trajectory")
        if step["p_stop"] >= threshold:
            return trajectory[: pos + 1]
    return None


def main(argv):
    as_json = "--json" in argv
    argv = [a for a in argv if a != "--json"]
    if len(argv) not in (5, 6):
        sys.exit(__doc__)
    data, here_dir, rule_dir, split, policy = argv[:5]
    thresholds = [float(t) for t in argv[5].split(",")] if len(argv) == 6 else DEFAULT
    if policy == "random":
        sys.exit("random: its episodes share one random generator, so a threshold changes the other episodes too")
    gt = instructions(data, split)
    records = load(here_dir, split, policy, "episodes.jsonl")
    here = load(here_dir, split, policy, "predictions.json")
    ruled = load(rule_dir, split, policy, "predictions.json")
    dists = Distances(data)

    def score(iid, trajectory):
        if iid not in gt:
            sys.exit(f"{iid}: not an R2R {split} instruction")
        it = gt[iid]
        d = dists(it["scan"])
        path = dedup(trajectory)
        goal = it["path"][-1]
        tl = length(d, path)
        success = d[path[-1]][goal] < MARGIN
        return success, spl_of(success, d[it["path"][0]][goal], tl), tl

    rows = []
    for th in thresholds:
        sr = spl = tl = cuts = 0.0
        for iid, r in records.items():
            if iid not in here or iid not in ruled:
                sys.exit(f"{iid}: missing from the predictions of {here_dir} or {rule_dir}")
            c = cut(r, viewpoints(here[iid]), th)
            cuts += c is not None
            s, p, t = score(iid, c if c is not None else viewpoints(ruled[iid]))
            sr, spl, tl = sr + s, spl + p, tl + t
        n = len(records)
        rows.append({"threshold": th, "sr": 100 * sr / n, "spl": 100 * spl / n, "tl": tl / n,
                     "stopped_at_threshold": 100 * cuts / n, "episodes": n})
    if as_json:
        print(json.dumps(rows))
        return
    print(f"{split} {policy}: {len(records)} episodes")
    print("| stop threshold | SR | SPL | TL | stopped at the threshold |")
    print("|---:|---:|---:|---:|---:|")
    for r in rows:
        print(f"| {r['threshold']:.2f} | {r['sr']:.2f} | {r['spl']:.2f} | {r['tl']:.2f} | "
              f"{r['stopped_at_threshold']:.1f}% |")


if __name__ == "__main__":
    main(sys.argv[1:])
