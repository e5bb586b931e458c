#!/usr/bin/env python3
"""The control for following instructions: an R2R file whose paths keep their starts, headings
and goals but carry the instructions of another path of the same file (a random derangement
of the records' instruction lists, one seed). An agent that scores as well on it as on the
real file does not follow its instructions; what it loses measures what the words carry.

    python3 scripts/diagnose/shuffle_instructions.py DATA/r2r/R2R_val_seen.json OUT.json [SEED]
    meta-explore eval --config RUN --checkpoint W --episodes OUT.json --split val_seen

Reads and writes gzip when the name ends in .gz. The output is written to a temporary file
and renamed, so a failed run leaves nothing behind.
"""
import gzip
import json
import os
import random
import sys


def read(path):
    opener = gzip.open if path.endswith(".gz") else open
    with opener(path, "rt") as f:
        return json.load(f)


def write(path, records):
    tmp = path + ".tmp"
    opener = gzip.open if path.endswith(".gz") else open
    try:
        with opener(tmp, "wt") as f:
            json.dump(records, f)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)


def shuffled(records, seed):
    """Each record gets the instructions of another record (a derangement: none keeps its own)."""
    if len(records) < 2:
        raise SystemExit("need at least two records to shuffle instructions between")
    order = list(range(len(records)))
    random.Random(seed).shuffle(order)
    # Record order[k] takes the instructions of order[k + 1]: a single cycle, so none keeps its own.
    out = [dict(r) for r in records]
    for k, i in enumerate(order):
        j = order[(k + 1) % len(order)]
        out[i]["instructions"] = records[j]["instructions"]
    return out


def main():
    if len(sys.argv) not in (3, 4):
        raise SystemExit(__doc__)
    src, dst = sys.argv[1], sys.argv[2]
    seed = int(sys.argv[3]) if len(sys.argv) == 4 else 0
    records = read(src)
    for k, r in enumerate(records):
        if "instructions" not in r or "path" not in r:
            raise SystemExit(f"{src}: record {k} has no instructions or path")
    write(dst, shuffled(records, seed))
    print(f"{len(records)} records, instructions shuffled between paths (seed {seed}) -> {dst}")


if __name__ == "__main__":
    main()
