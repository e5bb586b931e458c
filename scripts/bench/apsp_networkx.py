#!/usr/bin/env python3
"""Baseline for `meta-explore bench env`: load every Matterport3D connectivity graph and
compute all-pairs shortest paths and lengths with networkx, exactly as R2R's
`load_nav_graphs` + `nx.all_pairs_dijkstra_path(_length)` do. Prints JSON with the seconds.

usage: apsp_networkx.py DATA_DIR
"""
import json
import os
import sys
import time

import networkx as nx


def load_nav_graphs(conn_dir, scans):
    def distance(a, b):
        return ((a["pose"][3] - b["pose"][3]) ** 2 + (a["pose"][7] - b["pose"][7]) ** 2
                + (a["pose"][11] - b["pose"][11]) ** 2) ** 0.5

    graphs = {}
    for scan in scans:
        with open(os.path.join(conn_dir, f"{scan}_connectivity.json")) as f:
            data = json.load(f)
        g = nx.Graph()
        for i, item in enumerate(data):
            if item["included"]:
                for j, conn in enumerate(item["unobstructed"]):
                    if conn and data[j]["included"]:
                        g.add_edge(item["image_id"], data[j]["image_id"], weight=distance(item, data[j]))
        graphs[scan] = g
    return graphs


def main():
    root = sys.argv[1]
    conn = os.path.join(root, "connectivity")
    with open(os.path.join(conn, "scans.txt")) as f:
        scans = [s.strip() for s in f if s.strip()]
    t = time.perf_counter()
    graphs = load_nav_graphs(conn, scans)
    paths = {s: dict(nx.all_pairs_dijkstra_path(g)) for s, g in graphs.items()}
    dists = {s: dict(nx.all_pairs_dijkstra_path_length(g)) for s, g in graphs.items()}
    secs = time.perf_counter() - t
    print(json.dumps({"seconds": secs, "scans": len(graphs),
                      "nodes": sum(g.number_of_nodes() for g in graphs.values()),
                      "pairs": sum(len(d) for s in dists.values() for d in s.values()),
                      "paths": sum(len(d) for s in paths.values() for d in s.values())}))


if __name__ == "__main__":
    main()
