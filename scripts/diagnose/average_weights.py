#!/usr/bin/env python3
"""A uniform average of exported agents ("model soup", Wortsman et al. 2022): the fine-tunes of
one agent, averaged tensor by tensor, for `meta-explore eval --checkpoint OUT`.

    python3 scripts/diagnose/average_weights.py OUT.safetensors A.safetensors B.safetensors [...]

Every input must hold the same tensors with the same shapes and carry the same architecture
(`config` in the metadata); the output keeps the first input's metadata. Needs numpy and
safetensors. Writes to a temporary file and renames it.
"""
import json
import os
import sys

import numpy as np
from safetensors import safe_open
from safetensors.numpy import save_file


def main():
    if len(sys.argv) < 4:
        raise SystemExit(__doc__)
    out, inputs = sys.argv[1], sys.argv[2:]
    files = [safe_open(p, "np") for p in inputs]
    meta = files[0].metadata() or {}
    keys = sorted(files[0].keys())
    for p, f in zip(inputs[1:], files[1:]):
        m = f.metadata() or {}
        if json.loads(m.get("config", "null")) != json.loads(meta.get("config", "null")):
            raise SystemExit(f"{p}: another architecture (metadata config) than {inputs[0]}")
        if sorted(f.keys()) != keys:
            raise SystemExit(f"{p}: other tensors than {inputs[0]}")
    avg = {}
    for k in keys:
        first = files[0].get_tensor(k)
        acc = np.zeros(first.shape, dtype=np.float64)
        for p, f in zip(inputs, files):
            t = f.get_tensor(k)
            if t.shape != first.shape:
                raise SystemExit(f"{p}: tensor {k} is {t.shape}, not {first.shape}")
            acc += t.astype(np.float64)
        avg[k] = (acc / len(files)).astype(first.dtype)
    tmp = out + ".tmp"
    try:
        save_file(avg, tmp, metadata=meta)
        os.replace(tmp, out)
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)
    print(f"averaged {len(inputs)} agents ({len(keys)} tensors) -> {out}")


if __name__ == "__main__":
    main()
