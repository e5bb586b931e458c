#!/bin/sh
# The recipe study of issue 14, item 1: variants of one stage-1 recipe, each trained for the
# same wall-time budget, judged on val_seen only (val_unseen is kept for the final tables).
#
#   scripts/recipe_study.sh [OUT] [MINUTES] [VARIANT...]
#
# Base recipe: configs/r2r_match.toml (BASE=... to change it). OUT (default
# checkpoints/study) gets one folder per variant: the run (checkpoints git-ignored), its
# `eval/` of best.bpk (val_seen, policies none and spectral; 1,000 train episodes, policy
# none, for train SR), `variant.toml` (the config it trained), `edits.txt` (what it changes),
# copies of the run's `metrics.jsonl` and `state.json`, and `done` when it is complete (a
# rerun skips it). Then `OUT/study.md` tables
# every variant's val_seen SR / SPL, train SR, iterations and updates, and `OUT/curves.svg`
# plots their learning curves. Every run gets MINUTES (default 5) of wall time after loading
# (`train --stop-after-minutes`), validations included, so a recipe that costs more per
# iteration gets fewer iterations. Variants (all by default):
#   base        the base recipe (batch 8, lr 1e-3)
#   batch16     batch 16, lr 1.4e-3 (lr scaled by the square root of the batch)
#   batch32     batch 32, lr 2e-3
#   corr        L_corr weight 0.5 (the paper's loss; 0 in the base)
#   objects     REVERIE-box `objects` features, no names, no word match
#   objpos      the dense `objpos` features, no names, no word match
#   boxnamed    `objects_named` (box objects only) with the word match
#   wide        map width 256 (base 128)
#   minilm      MiniLM trained (freeze_language = false; every layer: the config has no
#               top-layers option), instructions re-encoded every iteration
#   nodetour    detour probability 0 (base 0.2)
#   detour4     detour probability 0.4
# Warm-up and checkpoint spacing are kept in episodes (800 and 1,600) whatever the batch.
# The data folder comes from METAEXPLORE_DATA (or DATA_DIR); the binary from BIN (default:
# target/release/meta-explore, built when missing).
set -eu
OUT=${1:-checkpoints/study}
MINUTES=${2:-5}
[ $# -ge 2 ] && shift 2 || shift $#
VARIANTS=${*:-base batch16 batch32 corr objects objpos boxnamed wide minilm nodetour detour4}
BASE=${BASE:-configs/r2r_match.toml}
BIN=${BIN:-target/release/meta-explore}
[ -x "$BIN" ] || cargo build --release
DATA_ARGS=""
[ -n "${DATA_DIR:-}" ] && DATA_ARGS="--data-dir $DATA_DIR"

# sed expressions of a variant: a key = value per line of the base config.
edits() {
    case $1 in
    base) echo "" ;;
    batch16) echo "batch_size=16 lr=1.4e-3" ;;
    batch32) echo "batch_size=32 lr=2e-3" ;;
    corr) echo "corr=0.5" ;;
    objects) echo 'features="objects" word_match=false' ;;
    objpos) echo 'features="objpos" word_match=false' ;;
    boxnamed) echo 'features="objects_named"' ;;
    wide) echo "map_hidden=256" ;;
    minilm) echo "freeze_language=false" ;;
    nodetour) echo "detour=0.0" ;;
    detour4) echo "detour=0.4" ;;
    *) echo "unknown variant $1" >&2; exit 2 ;;
    esac
}

variant_config() { # NAME FILE: the base with the variant's keys set, fails on a missing key
    cp "$BASE" "$2"
    batch=8
    for kv in $(edits "$1"); do
        key=${kv%%=*} val=${kv#*=}
        grep -q "^$key = " "$2" || { echo "$BASE has no key $key" >&2; exit 2; }
        sed -i "s|^$key = .*|$key = $val|" "$2"
        [ "$key" = batch_size ] && batch=$val
    done
    sed -i "s|^warmup_iters = .*|warmup_iters = $((800 / batch))|; \
s|^checkpoint_every = .*|checkpoint_every = $((1600 / batch))|; \
s|^iters = .*|iters = $((24000 / batch))|" "$2"
}

# Unknown names fail here, before anything trains (not inside a command substitution).
for v in $VARIANTS; do
    case $v in */* | .*) echo "bad variant name $v" >&2; exit 2 ;; esac
    edits "$v" > /dev/null
done
mkdir -p "$OUT"
for v in $VARIANTS; do
    dir="$OUT/$v"
    if [ -f "$dir/done" ]; then
        echo "== $v: done already ($dir)"
        continue
    fi
    rm -rf "$dir"
    mkdir -p "$dir"
    variant_config "$v" "$dir/variant.toml"
    echo "== $v: training $MINUTES min ($(edits "$v"))"
    # shellcheck disable=SC2086
    "$BIN" train --config "$dir/variant.toml" $DATA_ARGS --out "$dir/run" \
        --stop-after-minutes "$MINUTES"
    cp "$dir/run/metrics.jsonl" "$dir/run/state.json" "$dir/"
    edits "$v" > "$dir/edits.txt"
    # shellcheck disable=SC2086
    "$BIN" eval --config "$dir/variant.toml" $DATA_ARGS --checkpoint "$dir/run/best.bpk" \
        --split val_seen --exploit none,spectral --out "$dir/eval"
    # shellcheck disable=SC2086
    "$BIN" eval --config "$dir/variant.toml" $DATA_ARGS --checkpoint "$dir/run/best.bpk" \
        --split train --limit 1000 --exploit none --out "$dir/eval"
    touch "$dir/done"
done
# shellcheck disable=SC2086
"$BIN" analyze study --dir "$OUT" $VARIANTS
