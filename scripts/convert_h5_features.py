#!/usr/bin/env python3
"""Convert a DUET-style HDF5 view-feature file into the safetensors layout that
`features = "file"` reads: one float32 tensor [36, D] per "{scan}_{viewpoint}".

DUET's files (e.g. pth_vit_base_patch16_224_imagenet.hdf5) hold one dataset per
"{scan}_{viewpoint}" of shape [36, D'] (image features, sometimes followed by class logits);
--dim keeps the first D columns (768 for ViT-B/16 features).

usage: convert_h5_features.py INPUT.hdf5 OUTPUT.safetensors [--dim D]
needs: pip install h5py numpy safetensors
"""
import argparse
import os
import sys

import h5py
import numpy as np
from safetensors.numpy import save_file


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("input")
    ap.add_argument("output")
    ap.add_argument("--dim", type=int, default=None, help="keep the first DIM feature columns")
    args = ap.parse_args()
    tensors = {}
    with h5py.File(args.input, "r") as f:
        for key in f.keys():
            ft = np.asarray(f[key][...], dtype=np.float32)
            if ft.ndim != 2 or ft.shape[0] != 36:
                sys.exit(f"error: {args.input}: dataset {key} has shape {ft.shape}, expected [36, D]")
            if args.dim is not None:
                ft = ft[:, : args.dim]
            tensors[key] = np.ascontiguousarray(ft)
    if not tensors:
        sys.exit(f"error: {args.input}: no datasets")
    tmp = args.output + ".tmp"
    save_file(tensors, tmp)
    os.replace(tmp, args.output)
    print(f"wrote {len(tensors)} viewpoints of dim {next(iter(tensors.values())).shape[1]} to {args.output}")


if __name__ == "__main__":
    main()
