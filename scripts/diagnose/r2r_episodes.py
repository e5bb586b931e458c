"""What the R2R diagnostics (`stop_threshold.py`, `spl_loss.py`) share: an `eval` folder's
files, a split's instructions, each scan's graph distances, and the path metrics of
scripts/reference/r2r_eval.py. Needs networkx."""
import json
import os
import sys

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "reference"))
import networkx as nx  # noqa: E402
from r2r_eval import MARGIN, load_graph  # noqa: E402,F401  (MARGIN: re-exported)


def load(folder, split, policy, kind):
    """`{split}.{policy}.{kind}` of an `eval` output folder, by instruction id."""
    path = os.path.join(folder, f"{split}.{policy}.{kind}")
    try:
        with open(path) as f:
            if kind.endswith(".jsonl"):
                return {r["instr_id"]: r for r in map(json.loads, filter(str.strip, f))}
            return {p["instr_id"]: p for p in json.load(f)}
    except (OSError, ValueError, KeyError) as e:
        sys.exit(f"{path}: {e}")


def viewpoints(prediction):
    return [t[0] for t in prediction["trajectory"]]


def instructions(data, split):
    """The split's R2R items by instruction id (`{path_id}_{j}`)."""
    with open(os.path.join(data, "r2r", f"R2R_{split}.json")) as f:
        items = json.load(f)
    return {f"{it['path_id']}_{j}": it for it in items for j in range(len(it["instructions"]))}


class Distances:
    """All-pairs shortest-path lengths per scan, computed once each."""

    def __init__(self, data):
        self.data, self.scans = data, {}

    def __call__(self, scan):
        if scan not in self.scans:
            self.scans[scan] = dict(nx.all_pairs_dijkstra_path_length(load_graph(self.data, scan)))
        return self.scans[scan]


def dedup(trajectory):
    """The path without turns in place (consecutive repeats merged), as `meta-explore score`."""
    return [v for k, v in enumerate(trajectory) if k == 0 or trajectory[k - 1] != v]


def length(d, path):
    return sum(d[a][b] for a, b in zip(path[:-1], path[1:]))


def spl_of(success, shortest, tl):
    """An episode's SPL (R2R's eval.py)."""
    return float(success) * shortest / max(tl, shortest) if max(tl, shortest) > 0 else float(success)
