#!/usr/bin/env python3
"""Baseline of `meta-explore bench sos`: the NumPy SOS of scripts/reference/sos_numpy.py
(np.fft.fft2 of every present category's mask) over every BBox viewpoint. Files are parsed
first and not timed; prints {"viewpoints": n, "seconds": t} as JSON.

usage: sos_numpy.py --data-dir D [--limit N] [--downsample 4] [--eta 32]
"""
import argparse
import json
import os
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "reference"))
import sos_numpy as ref  # noqa: E402


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data-dir", required=True)
    ap.add_argument("--limit", type=int, default=None, help="only the first N viewpoints")
    ap.add_argument("--downsample", type=int, default=4)
    ap.add_argument("--eta", type=int, default=32)
    args = ap.parse_args()
    W, H = 2048 // args.downsample, 512 // args.downsample
    bbox_dir = os.path.join(args.data_dir, "reverie", "BBox")
    keys = sorted(f[:-5] for f in os.listdir(bbox_dir) if f.endswith(".json"))[: args.limit]
    objects = ref.load(args.data_dir, keys)
    t0 = time.perf_counter()
    for objs in objects.values():
        ref.sos_from_masks(ref.masks(objs, W, H), W, H, args.eta)
    seconds = time.perf_counter() - t0
    print(json.dumps({"viewpoints": len(objects), "seconds": seconds}))


if __name__ == "__main__":
    main()
