#!/usr/bin/env python3
"""Episodes where exploitation turned a success into a failure (docs/RESULTS.md, "S_nav on real
data"): R2R val_seen episodes that `eval --exploit spectral,none` scores as a success (final
viewpoint within 3 m of the goal, geodesic) without exploitation and as a failure with it,
among those where the `spectral` agent exploited at least once.

    python3 scripts/diagnose/spectral_failures.py DATA EVAL_DIR [--split val_seen] [--policy spectral]

Prints the count, then one line per episode: instr_id, the two final distances to the goal, and
the local goals with their scores. Standard library only.
"""
import argparse
import heapq
import json
import math
import os
import sys

SUCCESS = 3.0


def graph(data, scan):
    with open(os.path.join(data, "connectivity", f"{scan}_connectivity.json")) as f:
        nodes = json.load(f)
    pos = {n["image_id"]: (n["pose"][3], n["pose"][7], n["pose"][11]) for n in nodes}
    adj = {n["image_id"]: [] for n in nodes if n["included"]}
    for n in nodes:
        if not n["included"]:
            continue
        for j, seen in enumerate(n["unobstructed"]):
            if seen and nodes[j]["included"]:
                a, b = n["image_id"], nodes[j]["image_id"]
                adj[a].append((b, math.dist(pos[a], pos[b])))
    return adj


def distances(adj, source):
    d = {source: 0.0}
    queue = [(0.0, source)]
    while queue:
        x, u = heapq.heappop(queue)
        if x > d[u]:
            continue
        for v, w in adj[u]:
            if x + w < d.get(v, math.inf):
                d[v] = x + w
                heapq.heappush(queue, (x + w, v))
    return d


def final_viewpoints(path):
    with open(path) as f:
        return {p["instr_id"]: p["trajectory"][-1][0] for p in json.load(f)}


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("data")
    ap.add_argument("eval_dir")
    ap.add_argument("--split", default="val_seen")
    ap.add_argument("--policy", default="spectral")
    a = ap.parse_args()
    try:
        with open(os.path.join(a.data, "r2r", f"R2R_{a.split}.json")) as f:
            episodes = {e["path_id"]: e for e in json.load(f)}
        exploit = final_viewpoints(os.path.join(a.eval_dir, f"{a.split}.{a.policy}.predictions.json"))
        explore = final_viewpoints(os.path.join(a.eval_dir, f"{a.split}.none.predictions.json"))
        with open(os.path.join(a.eval_dir, f"{a.split}.{a.policy}.episodes.jsonl")) as f:
            records = [json.loads(line) for line in f]
    except (OSError, KeyError, ValueError) as e:
        sys.exit(f"error: {e}")
    graphs, out = {}, []
    for r in records:
        iid = r["instr_id"]
        e = episodes[int(iid.split("_")[0])]
        if e["scan"] not in graphs:
            graphs[e["scan"]] = graph(a.data, e["scan"])
        to_goal = distances(graphs[e["scan"]], e["path"][-1])
        d_exploit = to_goal.get(exploit[iid], math.inf)
        d_explore = to_goal.get(explore[iid], math.inf)
        goals = [(s["target"], s["goal_score"]) for s in r["steps"] if s["mode"] == "exploit"]
        if goals and d_exploit > SUCCESS and d_explore <= SUCCESS:
            out.append((iid, d_exploit, d_explore, goals))
    print(len(out))
    for iid, de, dn, goals in out:
        shown = ", ".join(f"{t[:6]} {s:.3f}" for t, s in goals)
        print(f"{iid}\t{a.policy} {de:.1f} m\tnone {dn:.1f} m\t{shown}")


if __name__ == "__main__":
    main()
