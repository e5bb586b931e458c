#!/bin/sh
# A long training run in legs that survives restarts and machine moves (issue 14, item 2).
#
#   scripts/long_run.sh CONFIG RUN KEEP [LEG]
#
# Trains CONFIG into the run folder RUN, LEG iterations at a time (default 500). After each
# leg it copies RUN/export/ (the weights without a frozen MiniLM, progress.json with the
# iteration count and the wall time, metrics.jsonl, run-config.toml and, with train.ema_decay,
# the weight average ema.safetensors, and best.safetensors, the run's best.bpk; a few MB
# each, and git stores a file identical to another once) to KEEP, a
# folder meant to be committed (e.g. checkpoints/experiments/NAME); with COMMIT=1 it also
# commits KEEP. A restart continues from RUN's last checkpoint with the optimiser state when
# RUN exists, else (a new machine) from KEEP's export with a fresh optimiser. Run it in the
# background:
#
#   nohup scripts/long_run.sh configs/r2r.toml checkpoints/r2r_long \
#       checkpoints/experiments/r2r_long > r2r_long.log 2>&1 &
#
# The data folder comes from METAEXPLORE_DATA (or DATA_DIR); the binary from BIN (default:
# target/release/meta-explore, built when missing). A log grown past GZIP_LOG bytes (4 MB) is
# kept as KEEP/metrics.jsonl.gz. sh reads this file as it runs: editing it under a running
# run breaks that run's shell (run a copy to keep working on the script).
set -eu
[ $# -ge 3 ] || { sed -n '2,22p' "$0"; exit 2; }
CONFIG=$1 RUN=$2 KEEP=$3 LEG=${4:-500}
BIN=${BIN:-target/release/meta-explore}
[ -x "$BIN" ] || cargo build --release
DATA_ARGS=""
[ -n "${DATA_DIR:-}" ] && DATA_ARGS="--data-dir $DATA_DIR"

iter_of() { # the "iter" of a state.json / progress.json, or 0
    [ -f "$1" ] && sed -n 's/^ *"iter": *\([0-9]*\).*/\1/p' "$1" || echo 0
}

while :; do
    if [ -f "$RUN/state.json" ]; then
        START="--resume"; done_iters=$(iter_of "$RUN/state.json")
    elif [ -f "$KEEP/progress.json" ]; then
        START="--resume-from $KEEP"; done_iters=$(iter_of "$KEEP/progress.json")
    else
        START=""; done_iters=0
    fi
    next=$((done_iters + LEG))
    echo "$(date -u +%FT%TZ) leg from iteration $done_iters to $next"
    # shellcheck disable=SC2086
    "$BIN" train --config "$CONFIG" --out "$RUN" $DATA_ARGS $START --stop-after "$next"
    # An export whose schedule is complete leaves nothing to train (and no export/ to keep).
    if [ ! -d "$RUN/export" ] && [ "$START" != "--resume" ]; then
        echo "$(date -u +%FT%TZ) done at iteration $done_iters: the schedule of $KEEP is complete"
        exit 0
    fi
    mkdir -p "$KEEP"
    cp "$RUN"/export/* "$KEEP"/
    # A log past GZIP_LOG bytes (default 4 MB) is kept gzipped, to stay small enough to commit;
    # train --resume-from reads metrics.jsonl or metrics.jsonl.gz.
    if [ "$(wc -c < "$KEEP/metrics.jsonl")" -gt "${GZIP_LOG:-4000000}" ]; then
        gzip -9 -n -f "$KEEP/metrics.jsonl"
    else
        rm -f "$KEEP/metrics.jsonl.gz"
    fi
    if [ "${COMMIT:-0}" = 1 ]; then
        git add "$KEEP" && git commit -q -m "long run $RUN: iteration $(iter_of "$KEEP/progress.json")" -- "$KEEP" || true
    fi
    now=$(iter_of "$RUN/state.json")
    # The schedule is done when a leg ends short of its stop.
    [ "$now" -lt "$next" ] && break
done
echo "$(date -u +%FT%TZ) done at iteration $(iter_of "$RUN/state.json")"
