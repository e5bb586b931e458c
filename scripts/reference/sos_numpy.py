#!/usr/bin/env python3
"""Independent NumPy implementation of the Scene Object Spectrum (docs/DESIGN.md section 3), for
checking `meta-explore features sos` and as the baseline of `meta-explore bench sos`.

Reads REVERIE BBox files ({scan}_{viewpoint}.json) and matterport/category_mapping.tsv from
a data directory and prints {"{scan}_{viewpoint}": [[eta floats] * 40]} as JSON.

usage: sos_numpy.py --data-dir D [--keys scan_vp,scan_vp,...] [--downsample 4] [--eta 32]
needs: numpy
"""
import argparse
import csv
import json
import math
import os
import sys

import numpy as np

K = 40


def category_map(path):
    """raw name (lower case, '#'/'_' as spaces) -> mpcat40 index; 41 (unlabeled) -> 0."""
    out = {}
    with open(path, newline="") as f:
        for row in csv.DictReader(f, delimiter="\t"):
            k = int(row["mpcat40index"])
            out[row["raw_category"].strip().lower().replace("#", " ").replace("_", " ")] = 0 if k > K else k
    return out


def lookup(cmap, name, mpcat40_names):
    key = name.strip().lower().replace("#", " ").replace("_", " ")
    if key in cmap:
        return cmap[key]
    return mpcat40_names.get(key.replace(" ", "_"), 0)


def pixel_angles(px, py, view_elev):
    f = 240.0 / math.tan(math.pi / 6)
    right, down, forward = px - 320.0, py - 240.0, f
    up = -down * math.cos(view_elev) + forward * math.sin(view_elev)
    ahead = forward * math.cos(view_elev) + down * math.sin(view_elev)
    return math.atan2(right, ahead), math.atan2(up, math.hypot(right, ahead))


def box_cells(view, box, W, H):
    """Columns (list, mod W) and rows (r0, r1 inclusive) a view box covers, or None."""
    x, y, w, h = box
    if not all(math.isfinite(v) for v in box) or w <= 0 or h <= 0 or not 0 <= view < 36:
        return None
    x0, x1 = max(x, 0.0), min(x + w, 640.0)
    y0, y1 = max(y, 0.0), min(y + h, 480.0)
    if x0 >= x1 or y0 >= y1:
        return None
    vh = (view % 12) * math.pi / 6
    ve = (view // 12 - 1) * math.pi / 6
    rays = [pixel_angles(px, py, ve) for px, py in ((x0, y0), (x1, y0), (x0, y1), (x1, y1))]
    hs = [r[0] for r in rays]
    es = [r[1] for r in rays]
    u0 = W * (vh + min(hs)) / (2 * math.pi)
    u1 = W * (vh + max(hs)) / (2 * math.pi)
    row = lambda e: min(max(H * (0.5 - e / (math.pi / 2)), 0.0), float(H))
    r0, r1 = row(max(es)), row(min(es))
    c0 = math.floor(u0)
    c1 = max(math.ceil(u1) - 1, c0)
    ncols = min(c1 - c0 + 1, W)
    rr0 = min(math.floor(r0), H - 1)
    rr1 = min(max(max(math.ceil(r1) - 1, 0), rr0), H - 1)
    cols = [(c0 + i) % W for i in range(ncols)]
    return cols, rr0, rr1


def masks(objects, W, H):
    """objects: [(category, view, [x, y, w, h])] -> {category: H x W float mask}."""
    out = {}
    for k, view, box in objects:
        if not 1 <= k <= K:
            continue
        cells = box_cells(view, box, W, H)
        if cells is None:
            continue
        cols, r0, r1 = cells
        m = out.setdefault(k, np.zeros((H, W)))
        m[r0 : r1 + 1, cols] = 1.0
    return out


def sos_from_masks(ms, W, H, eta):
    out = np.zeros((K, eta))
    norm = math.log(1.0 + W * H)
    for k, m in ms.items():
        s = np.log1p(np.abs(np.fft.fft2(m)))
        out[k - 1] = s.mean(axis=0)[:eta] / norm
    return out


def read_bbox(path, cmap, names):
    with open(path) as f:
        data = json.load(f)
    objects = []
    for _, objs in data.items():
        for _, o in objs.items():
            k = lookup(cmap, o["name"], names)
            for view, box in zip(o["visible_pos"], o["bbox2d"]):
                objects.append((k, int(view), [float(v) for v in box]))
    return objects


def load(data_dir, keys=None):
    cmap = category_map(os.path.join(data_dir, "matterport", "category_mapping.tsv"))
    names = {}
    mp = os.path.join(data_dir, "matterport", "mpcat40.tsv")
    if os.path.exists(mp):
        with open(mp, newline="") as f:
            for row in csv.DictReader(f, delimiter="\t"):
                i = int(row["mpcat40index"])
                if 1 <= i <= K:
                    names[row["mpcat40"]] = i
    bbox_dir = os.path.join(data_dir, "reverie", "BBox")
    if keys is None:
        keys = sorted(f[:-5] for f in os.listdir(bbox_dir) if f.endswith(".json"))
    return {key: read_bbox(os.path.join(bbox_dir, key + ".json"), cmap, names) for key in keys}


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data-dir", required=True)
    ap.add_argument("--keys", default=None, help="comma-separated {scan}_{viewpoint} keys (default: all)")
    ap.add_argument("--downsample", type=int, default=4)
    ap.add_argument("--eta", type=int, default=32)
    args = ap.parse_args()
    W, H = 2048 // args.downsample, 512 // args.downsample
    keys = args.keys.split(",") if args.keys else None
    try:
        objects = load(args.data_dir, keys)
    except (OSError, KeyError, ValueError) as e:
        sys.exit(f"error: {e}")
    out = {key: sos_from_masks(masks(objs, W, H), W, H, args.eta).tolist() for key, objs in objects.items()}
    json.dump(out, sys.stdout)


if __name__ == "__main__":
    main()
