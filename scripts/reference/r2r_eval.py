#!/usr/bin/env python3
"""Independent R2R evaluation used by the tests to check `meta-explore score`.

Graphs as R2R's `load_nav_graphs` (networkx, Dijkstra); metrics as R2R's eval.py (TL, NE,
SR with a 3 m margin, oracle SR, SPL), nDTW/SDTW (Ilharco et al. 2019) and CLS (Jain et al.
2019). Consecutive repeats of a viewpoint in a trajectory (turning in place) are merged before
the path metrics, as `meta-explore score` does.

usage: r2r_eval.py DATA_DIR SPLIT PREDICTIONS.json OUT.json
"""
import json
import math
import os
import sys

import networkx as nx

MARGIN = 3.0


def load_graph(root, scan):
    with open(os.path.join(root, "connectivity", f"{scan}_connectivity.json")) as f:
        data = json.load(f)
    g = nx.Graph()
    for i, item in enumerate(data):
        if item["included"]:
            for j, conn in enumerate(item["unobstructed"]):
                if conn and data[j]["included"]:
                    a, b = item["pose"], data[j]["pose"]
                    w = math.sqrt((a[3] - b[3]) ** 2 + (a[7] - b[7]) ** 2 + (a[11] - b[11]) ** 2)
                    g.add_edge(item["image_id"], data[j]["image_id"], weight=w)
    return g


def main():
    root, split, pred_file, out_file = sys.argv[1:5]
    with open(os.path.join(root, "r2r", f"R2R_{split}.json")) as f:
        items = json.load(f)
    gt = {}
    for it in items:
        for j, _ in enumerate(it["instructions"]):
            gt[f"{it['path_id']}_{j}"] = it
    with open(pred_file) as f:
        preds = json.load(f)
    graphs, dists = {}, {}
    out = {}
    for p in preds:
        it = gt[p["instr_id"]]
        scan = it["scan"]
        if scan not in graphs:
            graphs[scan] = load_graph(root, scan)
            dists[scan] = dict(nx.all_pairs_dijkstra_path_length(graphs[scan]))
        d = dists[scan]
        path = []
        for vp, _, _ in p["trajectory"]:
            if not path or path[-1] != vp:
                path.append(vp)
        ref = it["path"]
        goal = ref[-1]
        tl = sum(d[a][b] for a, b in zip(path[:-1], path[1:]))
        ne = d[path[-1]][goal]
        oe = min(d[v][goal] for v in path)
        success = ne < MARGIN
        shortest = d[ref[0]][goal]
        spl = float(success) * shortest / max(tl, shortest) if max(tl, shortest) > 0 else float(success)
        # nDTW
        n, m = len(path), len(ref)
        dtw = [[math.inf] * (m + 1) for _ in range(n + 1)]
        dtw[0][0] = 0.0
        for i in range(1, n + 1):
            for j in range(1, m + 1):
                dtw[i][j] = d[path[i - 1]][ref[j - 1]] + min(dtw[i - 1][j], dtw[i][j - 1], dtw[i - 1][j - 1])
        ndtw = math.exp(-dtw[n][m] / (m * MARGIN))
        # CLS
        pc = sum(math.exp(-min(d[r][q] for q in path) / MARGIN) for r in ref) / m
        ref_len = sum(d[a][b] for a, b in zip(ref[:-1], ref[1:]))
        epl = pc * ref_len
        denom = epl + abs(epl - tl)
        ls = epl / denom if denom > 0 else 1.0
        out[p["instr_id"]] = {
            "trajectory_length": tl, "nav_error": ne, "oracle_error": oe,
            "success": success, "oracle_success": oe < MARGIN, "spl": spl,
            "ndtw": ndtw, "sdtw": ndtw if success else 0.0, "cls": pc * ls,
        }
    with open(out_file, "w") as f:
        json.dump(out, f)


if __name__ == "__main__":
    main()
