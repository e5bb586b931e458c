#!/usr/bin/env python3
"""Where an R2R agent's SPL goes: the successful episodes' extra path, split by phase.

SR - SPL is the sum over successes of 1 - shortest / TL. This splits each success's walk
into three phases and charges each its share of the loss:

- **approach**: the start to the first node within 3 m of the goal (the success radius);
  its excess over the shortest distance is detours on the way;
- **after arrival**: from there to where the agent stopped or ran out of steps (it passed or
  reached the goal region and walked on);
- **stop rule**: the walk the stop rule (`best_stop`, `best_progress`) added after the agent
  stopped or ran out of steps.

A negative approach (the first node within 3 m is nearer the start than the goal) counts as
none, so the extra metres can add up to more than TL minus the shortest distance; the SPL
shares always add up to SR - SPL.

It also prints two SPLs at the same successes: of an agent that stopped at its first arrival
(an upper bound on what a better stop buys, since that node is usually short of the goal and
the expert walks on to it), and of one that stopped where its own walk first stood on the
goal node itself (what stopping on recognising the goal buys, also a bound: it counts nodes
passed on a multi-node move, where the agent made no decision; successes whose own walk never
stood on it keep their walk). And how many successes ran out of steps, how many moves the
successes made after their first arrival (a first arrival on the stop rule's walk counted
apart), and the failures split into those that never came within 3 m (on any part of the
walk) and those that did and ended elsewhere.

    meta-explore eval ... --split val_unseen --exploit none --out EVAL
    python3 scripts/diagnose/spl_loss.py DATA EVAL val_unseen none

`--json` after the arguments prints the figures as JSON instead. Metrics as
scripts/reference/r2r_eval.py. Needs networkx.
"""
import json
import sys

from r2r_episodes import MARGIN, Distances, dedup, instructions, length, load, spl_of, viewpoints


def own_walk_end(record, path):
    """The index in `path` where the agent's own walk ended and the stop rule's began. Every
    move of the agent's own counts toward the budget (`counted_moves`; not so under `jump`,
    refused) and the stop rule's walk does not, so it begins after `counted_moves` moves."""
    end = record["counted_moves"]
    if end > len(path) - 1 or (not record.get("ended_at") and end != len(path) - 1):
        sys.exit(f"{record['instr_id']}: {end} counted moves on a path of {len(path) - 1}")
    return end


def main(argv):
    as_json = "--json" in argv
    argv = [a for a in argv if a != "--json"]
    if len(argv) != 4:
        sys.exit(__doc__)
    data, folder, split, policy = argv
    if policy == "jump":
        sys.exit("jump: its moves do not count toward the budget, so its walks cannot be split")
    gt = instructions(data, split)
    records = load(folder, split, policy, "episodes.jsonl")
    preds = load(folder, split, policy, "predictions.json")
    dists = Distances(data)
    n = len(preds)
    sr = spl = first_spl = goal_spl = 0.0
    moves_after = {"0": 0, "1": 0, "2+": 0, "arrived on the stop rule's walk": 0}
    failures = {"never arrived": 0, "arrived, ended elsewhere": 0}
    loss = {"approach": 0.0, "after arrival": 0.0, "stop rule": 0.0}
    metres = {k: 0.0 for k in loss}
    budget = 0
    for iid, p in preds.items():
        if iid not in gt or iid not in records:
            sys.exit(f"{iid}: not an R2R {split} instruction, or no episode record")
        it = gt[iid]
        d = dists(it["scan"])
        path = dedup(viewpoints(p))
        goal = it["path"][-1]
        if d[path[-1]][goal] >= MARGIN:
            arrived = any(d[v][goal] < MARGIN for v in path)
            failures["arrived, ended elsewhere" if arrived else "never arrived"] += 1
            continue
        shortest = d[it["path"][0]][goal]
        tl = length(d, path)
        arrive = next(k for k, v in enumerate(path) if d[v][goal] < MARGIN)
        own = own_walk_end(records[iid], path)
        # An arrival only on the stop rule's walk back leaves no "after arrival" phase.
        reached = min(arrive, own)
        parts = {
            "approach": length(d, path[: reached + 1]) - shortest,
            "after arrival": length(d, path[reached : own + 1]) if arrive <= own else 0.0,
            "stop rule": length(d, path[own:]),
        }
        sr += 1
        s = spl_of(True, shortest, tl)
        spl += s
        first_spl += spl_of(True, shortest, length(d, path[: arrive + 1]))
        on_goal = path.index(goal) if goal in path[: own + 1] else len(path) - 1
        goal_spl += spl_of(True, shortest, length(d, path[: on_goal + 1]))
        if arrive > own:
            moves_after["arrived on the stop rule's walk"] += 1
        else:
            after = own - arrive
            moves_after[str(after) if after < 2 else "2+"] += 1
        budget += not records[iid]["stopped"]
        extra = sum(max(v, 0.0) for v in parts.values())
        for k, v in parts.items():
            metres[k] += max(v, 0.0)
            if extra > 0:
                loss[k] += (1 - s) * max(v, 0.0) / extra
    if as_json:
        print(json.dumps({"episodes": n, "successes": int(sr), "out_of_steps": budget,
                          "sr": 100 * sr / n, "spl": 100 * spl / n,
                          "first_arrival_spl": 100 * first_spl / n,
                          "first_goal_visit_spl": 100 * goal_spl / n,
                          "moves_after_arrival": moves_after,
                          "failures": failures,
                          "spl_lost": {k: 100 * v / n for k, v in loss.items()},
                          "extra_metres": {k: v / max(sr, 1) for k, v in metres.items()}}))
        return
    print(f"{split} {policy}: {n} episodes, {int(sr)} successes ({budget} of them ran out of steps)")
    print(f"SR {100 * sr / n:.2f}, SPL {100 * spl / n:.2f}: {100 * (sr - spl) / n:.2f} SPL lost to path length")
    print("| phase | extra metres per success | SPL lost |")
    print("|---|---:|---:|")
    for k in loss:
        print(f"| {k} | {metres[k] / max(sr, 1):.2f} | {100 * loss[k] / n:.2f} |")
    print(f"Stopping at the first arrival instead: SPL {100 * first_spl / n:.2f} at the same SR")
    print(f"Stopping where it first stood on the goal node: SPL {100 * goal_spl / n:.2f} at the same SR")
    print("Successes by their own moves after the first arrival: "
          + ", ".join(f"{k}: {v}" for k, v in moves_after.items()))
    print("Failures: " + ", ".join(f"{k}: {v}" for k, v in failures.items()))


if __name__ == "__main__":
    main(sys.argv[1:])
