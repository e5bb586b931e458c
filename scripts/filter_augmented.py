#!/usr/bin/env python3
"""Keep the speaker's instructions that an agent can follow: a follower filter for
back-translation's augmented data.

The speaker writes K instructions for each new path (`speaker write --per-path K`); the agent
follows every one (`eval --episodes AUG`, which writes each episode's metrics to
`{split}.{policy}.scores.jsonl`). This keeps, per path, the instruction the agent followed with
the highest nDTW, and only if that episode succeeded and reached `--min-ndtw`: an instruction
the agent cannot follow to the goal trains it on words that do not describe the path
(docs/RESULTS.md "Back-translation": the unfiltered instructions score about as much as human
instructions shuffled between paths).

    meta-explore speaker write --config configs/r2r_speaker.toml --data-dir DATA \\
        --speaker SPK --out aug_k3.json.gz --per-path 3 --paths 10000
    meta-explore eval --config RUN --data-dir DATA --checkpoint W --episodes aug_k3.json.gz \\
        --exploit spectral --out EVAL
    python3 scripts/filter_augmented.py aug_k3.json.gz EVAL/aug_k3.spectral.scores.jsonl \\
        aug_followed.json.gz [--min-ndtw 0.5]

Reads and writes gzip when a name ends in .gz; writes to a temporary file and renames it.
"""
import argparse
import gzip
import json
import os


def opener(path):
    return gzip.open if path.endswith(".gz") else open


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("augmented", help="the speaker's R2R file, K instructions per path")
    ap.add_argument("scores", help="eval's scores.jsonl for it")
    ap.add_argument("out", help="the filtered R2R file")
    ap.add_argument("--min-ndtw", type=float, default=0.0, help="keep only followed walks at least this faithful")
    a = ap.parse_args()
    with opener(a.augmented)(a.augmented, "rt") as f:
        records = json.load(f)
    scores = {}
    with open(a.scores) as f:
        for k, line in enumerate(f):
            s = json.loads(line)
            for key in ("instr_id", "success", "ndtw"):
                if key not in s:
                    raise SystemExit(f"{a.scores}: line {k + 1} has no {key}")
            scores[s["instr_id"]] = s
    out, missing = [], 0
    for r in records:
        best = None
        for j, text in enumerate(r["instructions"]):
            s = scores.get(f"{r['path_id']}_{j}")
            if s is None:
                missing += 1
                continue
            if s["success"] and s["ndtw"] >= a.min_ndtw and (best is None or s["ndtw"] > best[0]):
                best = (s["ndtw"], text)
        if best is not None:
            out.append(dict(r, instructions=[best[1]]))
    if missing:
        raise SystemExit(f"{a.scores}: {missing} instructions of {a.augmented} were not evaluated")
    ids = {f"{r['path_id']}_{j}" for r in records for j in range(len(r["instructions"]))}
    stray = [i for i in scores if i not in ids]
    if stray:
        raise SystemExit(f"{a.scores}: {len(stray)} episodes (e.g. {stray[0]}) are not instructions of {a.augmented}")
    tmp = a.out + ".tmp"
    try:
        with opener(a.out)(tmp, "wt") as f:
            json.dump(out, f)
        os.replace(tmp, a.out)
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)
    print(json.dumps({"paths": len(records), "kept": len(out), "min_ndtw": a.min_ndtw}))
    print(f"kept {len(out)} of {len(records)} paths ({100 * len(out) / max(len(records), 1):.1f}%) -> {a.out}")


if __name__ == "__main__":
    main()
