#!/usr/bin/env bash
# Regenerates every number of docs/RESULTS.md from the committed checkpoints (no training):
#   scripts/results.sh DATA_DIR [OUT_DIR]
# DATA_DIR holds connectivity/, r2r/, reverie/, minilm-l6/ (scripts/fetch_data.sh DATA_DIR).
# Each `eval` writes OUT_DIR/<task>/eval.md (the tables) and per-policy metrics, predictions
# and episodes. About 70 minutes on 2 cores.
set -euo pipefail
DATA=${1:?usage: scripts/results.sh DATA_DIR [OUT_DIR]}
OUT=${2:-results}
cd "$(dirname "$0")/.."
cargo build --release --quiet
BIN=target/release/meta-explore
mkdir -p "$OUT"

# Table 3 layout: every exploitation policy on both validation splits.
"$BIN" eval --config configs/r2r_dagger.toml --data-dir "$DATA" \
    --checkpoint checkpoints/published/r2r/agent.safetensors \
    --split val_seen,val_unseen --exploit all --out "$OUT/r2r"
"$BIN" eval --config configs/reverie.toml --data-dir "$DATA" \
    --checkpoint checkpoints/published/reverie/agent.safetensors \
    --split val_seen,val_unseen --exploit all --out "$OUT/reverie"

# The summary's tables (docs/RESULTS.md "Summary"): every policy with the published R2R agent,
# at the mode gate chosen on val_seen (0.1) and at the paper's (0.5), with the stop threshold
# chosen on val_seen; its fit of 1,000 train episodes; REVERIE's is "Weight averaging: REVERIE".
for g in 0.1 0.5; do
    "$BIN" eval --config checkpoints/published/r2r_match_envdrop_long2/run-config.toml --data-dir "$DATA" \
        --checkpoint checkpoints/published/r2r_match_envdrop_long2/agent.safetensors \
        --split val_seen,val_unseen --exploit all --explore-gate "$g" --stop-threshold 0.2 \
        --out "$OUT/summary/r2r_match_envdrop_long2.gate$g"
done
"$BIN" eval --config checkpoints/published/r2r_match_envdrop_long2/run-config.toml --data-dir "$DATA" \
    --checkpoint checkpoints/published/r2r_match_envdrop_long2/agent.safetensors \
    --split train,val_seen --limit 1000 --exploit spectral --explore-gate 0.1 --stop-threshold 0.2 \
    --out "$OUT/summary/r2r_match_envdrop_long2.train"

# The word-match agents (docs/RESULTS.md "REVERIE: grounding that reads the words" and
# "Blindness" item 9).
"$BIN" eval --config configs/reverie_match.toml --data-dir "$DATA" \
    --checkpoint checkpoints/published/reverie_match/agent.safetensors \
    --split val_seen,val_unseen --exploit all --out "$OUT/reverie_match"
"$BIN" eval --config configs/reverie_match.toml --data-dir "$DATA" \
    --checkpoint checkpoints/published/reverie_match/agent.safetensors \
    --split val_unseen --exploit none,spectral --blind --out "$OUT/blind/reverie_match"
"$BIN" eval --config configs/r2r_match_dagger.toml --data-dir "$DATA" \
    --checkpoint checkpoints/published/r2r_match/agent.safetensors \
    --split val_seen,val_unseen --exploit all --out "$OUT/r2r_match"
"$BIN" eval --config configs/r2r_match_dagger.toml --data-dir "$DATA" \
    --checkpoint checkpoints/published/r2r_match/agent.safetensors \
    --split val_unseen --exploit none --blind --out "$OUT/blind/r2r_match"

# The word-match agent after 4,500 more DAgger iterations (docs/RESULTS.md "A longer DAgger run").
"$BIN" eval --config checkpoints/published/r2r_match_long/run-config.toml --data-dir "$DATA" \
    --checkpoint checkpoints/published/r2r_match_long/agent.safetensors \
    --split val_seen,val_unseen --exploit all --out "$OUT/r2r_match_long"
"$BIN" eval --config checkpoints/published/r2r_match_long/run-config.toml --data-dir "$DATA" \
    --checkpoint checkpoints/published/r2r_match_long/agent.safetensors \
    --split val_unseen --exploit none,spectral --blind --out "$OUT/blind/r2r_match_long"

# Where episodes end (docs/RESULTS.md "Where episodes end"): DUET's best-stop rule and the
# progress monitor's, with the blindness check, and on REVERIE.
for rule in best_stop best_progress; do
    "$BIN" eval --config checkpoints/published/r2r_match_long/run-config.toml --data-dir "$DATA" \
        --checkpoint checkpoints/published/r2r_match_long/agent.safetensors \
        --split val_seen,val_unseen --exploit none,spectral --blind --stop-rule "$rule" \
        --out "$OUT/stop_rule/r2r_match_long.$rule"
    "$BIN" eval --config configs/reverie_match.toml --data-dir "$DATA" \
        --checkpoint checkpoints/published/reverie_match/agent.safetensors \
        --split val_seen,val_unseen --exploit none,spectral --stop-rule "$rule" \
        --out "$OUT/stop_rule/reverie_match.$rule"
done

# REVERIE stage 2, DAgger from the word-match REVERIE agent (docs/RESULTS.md "REVERIE: DAgger
# from the word-match agent"); its config ends episodes at the most confident stop.
"$BIN" eval --config checkpoints/published/reverie_match_dagger/run-config.toml --data-dir "$DATA" \
    --checkpoint checkpoints/published/reverie_match_dagger/agent.safetensors \
    --split val_seen,val_unseen --exploit all --out "$OUT/reverie_match_dagger"
"$BIN" eval --config checkpoints/published/reverie_match_dagger/run-config.toml --data-dir "$DATA" \
    --checkpoint checkpoints/published/reverie_match_dagger/agent.safetensors \
    --split val_unseen --exploit none,spectral --blind --out "$OUT/blind/reverie_match_dagger"
"$BIN" eval --config checkpoints/published/reverie_match_dagger/run-config.toml --data-dir "$DATA" \
    --checkpoint checkpoints/published/reverie_match_dagger/agent.safetensors \
    --split val_unseen --exploit spectral --stop-rule here --out "$OUT/stop_rule/reverie_match_dagger.here"

# The long R2R agent trained on with a moving average of its weights (docs/RESULTS.md
# "Weight averaging: R2R"); its config ends episodes at the most confident stop.
"$BIN" eval --config checkpoints/published/r2r_match_ema/run-config.toml --data-dir "$DATA" \
    --checkpoint checkpoints/published/r2r_match_ema/agent.safetensors \
    --split val_seen,val_unseen --exploit none,spectral --blind --out "$OUT/blind/r2r_match_ema"

# The stop threshold (docs/RESULTS.md "The stop threshold"): the sweep on val_seen from one
# `here` and one `best_stop` evaluation, then the chosen threshold on both splits.
for rule in here best_stop; do
    "$BIN" eval --config checkpoints/published/r2r_match_ema/run-config.toml --data-dir "$DATA" \
        --checkpoint checkpoints/published/r2r_match_ema/agent.safetensors \
        --split val_seen --exploit none,spectral --stop-rule "$rule" \
        --out "$OUT/stop_threshold/r2r_match_ema.$rule"
done
for policy in none spectral; do
    python3 scripts/diagnose/stop_threshold.py "$DATA" "$OUT/stop_threshold/r2r_match_ema.here" \
        "$OUT/stop_threshold/r2r_match_ema.best_stop" val_seen "$policy" \
        > "$OUT/stop_threshold/r2r_match_ema.val_seen.$policy.md"
done
"$BIN" eval --config checkpoints/published/r2r_match_ema/run-config.toml --data-dir "$DATA" \
    --checkpoint checkpoints/published/r2r_match_ema/agent.safetensors \
    --split val_seen,val_unseen --exploit none,spectral --blind --stop-threshold 0.2 \
    --out "$OUT/stop_threshold/r2r_match_ema.0.2"

# The same R2R run to the end of its schedule (docs/RESULTS.md "The stop threshold"), with
# and without the threshold.
for th in none 0.2; do
    "$BIN" eval --config checkpoints/published/r2r_match_ema8k/run-config.toml --data-dir "$DATA" \
        --checkpoint checkpoints/published/r2r_match_ema8k/agent.safetensors \
        --split val_seen,val_unseen --exploit none,spectral --blind --stop-threshold "$th" \
        --out "$OUT/stop_threshold/r2r_match_ema8k.$th"
done

for rule in here best_stop; do
    "$BIN" eval --config checkpoints/published/r2r_match_ema8k/run-config.toml --data-dir "$DATA" \
        --checkpoint checkpoints/published/r2r_match_ema8k/agent.safetensors \
        --split val_seen,val_unseen --exploit none,spectral --stop-rule "$rule" \
        --out "$OUT/stop_threshold/r2r_match_ema8k.$rule"
done
for split in val_seen val_unseen; do
    for policy in none spectral; do
        python3 scripts/diagnose/stop_threshold.py "$DATA" "$OUT/stop_threshold/r2r_match_ema8k.here" \
            "$OUT/stop_threshold/r2r_match_ema8k.best_stop" "$split" "$policy" 0.3,0.25,0.2,0.15 \
            > "$OUT/stop_threshold/r2r_match_ema8k.$split.$policy.md"
    done
done

# Two fine-tunes of r2r_match_ema8k and their control (docs/RESULTS.md "Two fine-tunes of
# r2r_match_ema8k"): feature dropout 0.3 (published), the stop-label weight, neither, dropout 0.5. Per agent:
# both splits blinded at each threshold given (none = off), a `here` evaluation, and the
# threshold sweep from it and the unthresholded one (val_seen picks the threshold).
finetune() {
    local dir=$1 agent=$2 th split policy
    shift 2
    for th in none "$@"; do
        "$BIN" eval --config "$dir/$agent/run-config.toml" --data-dir "$DATA" \
            --checkpoint "$dir/$agent/agent.safetensors" \
            --split val_seen,val_unseen --exploit none,spectral --blind --stop-threshold "$th" \
            --out "$OUT/finetunes/$agent.$th"
    done
    "$BIN" eval --config "$dir/$agent/run-config.toml" --data-dir "$DATA" \
        --checkpoint "$dir/$agent/agent.safetensors" \
        --split val_seen,val_unseen --exploit none,spectral --stop-rule here \
        --out "$OUT/finetunes/$agent.here"
    for split in val_seen val_unseen; do
        for policy in none spectral; do
            python3 scripts/diagnose/stop_threshold.py "$DATA" "$OUT/finetunes/$agent.here" \
                "$OUT/finetunes/$agent.none" "$split" "$policy" 0.5,0.4,0.3,0.25,0.2,0.15 \
                > "$OUT/finetunes/$agent.$split.$policy.md"
        done
    done
}
finetune checkpoints/published r2r_match_envdrop 0.2
finetune checkpoints/experiments r2r_match_stopw 0.5
finetune checkpoints/experiments r2r_match_stopw1
finetune checkpoints/experiments r2r_match_envdrop5
finetune checkpoints/published r2r_match_envdrop_long 0.2

# The mode gate (docs/RESULTS.md "The mode gate"): `spectral` on val_seen at five gates, with
# and without the stop threshold; val_unseen at the gates given; where the successes' SPL goes.
gate() {
    local dir=$1 agent=$2 th g
    shift 2
    for th in none 0.2; do
        for g in 0.5 0.3 0.2 0.1 0.05; do
            "$BIN" eval --config "$dir/$agent/run-config.toml" --data-dir "$DATA" \
                --checkpoint "$dir/$agent/agent.safetensors" --split val_seen --exploit spectral \
                --stop-threshold "$th" --explore-gate "$g" --out "$OUT/gate/$agent.val_seen.$th.$g"
        done
        for g in "$@"; do
            "$BIN" eval --config "$dir/$agent/run-config.toml" --data-dir "$DATA" \
                --checkpoint "$dir/$agent/agent.safetensors" --split val_unseen --exploit spectral \
                --stop-threshold "$th" --explore-gate "$g" --out "$OUT/gate/$agent.val_unseen.$th.$g"
            python3 scripts/diagnose/spl_loss.py "$DATA" "$OUT/gate/$agent.val_unseen.$th.$g" \
                val_unseen spectral > "$OUT/gate/$agent.val_unseen.$th.$g.spl.md"
        done
    done
}
gate checkpoints/published r2r_match_envdrop_long 0.05 0.1

# The third dropout leg at the gate chosen on val_seen (docs/RESULTS.md "A third dropout leg"),
# its gate sweep, the threshold sweep at that gate, and A2C from its start.
for th in none 0.2; do
    "$BIN" eval --config checkpoints/published/r2r_match_envdrop_long2/run-config.toml --data-dir "$DATA" \
        --checkpoint checkpoints/published/r2r_match_envdrop_long2/agent.safetensors \
        --split val_seen,val_unseen --exploit none,spectral --blind --explore-gate 0.1 \
        --stop-threshold "$th" --out "$OUT/gate/r2r_match_envdrop_long2.$th"
    python3 scripts/diagnose/spl_loss.py "$DATA" "$OUT/gate/r2r_match_envdrop_long2.$th" \
        val_unseen spectral > "$OUT/gate/r2r_match_envdrop_long2.$th.spl.md"
done
gate checkpoints/published r2r_match_envdrop_long2 0.5
"$BIN" eval --config checkpoints/published/r2r_match_envdrop_long2/run-config.toml --data-dir "$DATA" \
    --checkpoint checkpoints/published/r2r_match_envdrop_long2/agent.safetensors \
    --split val_seen --exploit spectral --explore-gate 0.1 --stop-rule here \
    --out "$OUT/gate/r2r_match_envdrop_long2.here"
python3 scripts/diagnose/stop_threshold.py "$DATA" "$OUT/gate/r2r_match_envdrop_long2.here" \
    "$OUT/gate/r2r_match_envdrop_long2.none" val_seen spectral 0.5,0.4,0.3,0.25,0.2,0.15 \
    > "$OUT/gate/r2r_match_envdrop_long2.val_seen.spectral.md"
for th in none 0.2; do
    "$BIN" eval --config checkpoints/experiments/r2r_match_envdrop_a2c/run-config.toml --data-dir "$DATA" \
        --checkpoint checkpoints/experiments/r2r_match_envdrop_a2c/agent.safetensors \
        --split val_seen,val_unseen --exploit none,spectral --explore-gate 0.05 \
        --stop-threshold "$th" --out "$OUT/gate/r2r_match_envdrop_a2c.$th"
done
# The fourth dropout leg and A2C from the third (docs/RESULTS.md "A fourth dropout leg", "A2C
# from the same agent"), at gate 0.1 with and without the threshold.
for th in none 0.2; do
    "$BIN" eval --config checkpoints/experiments/r2r_match_envdrop_long3/run-config.toml --data-dir "$DATA" \
        --checkpoint checkpoints/experiments/r2r_match_envdrop_long3/ema.safetensors \
        --split val_seen,val_unseen --exploit spectral --explore-gate 0.1 \
        --stop-threshold "$th" --out "$OUT/gate/r2r_match_envdrop_long3.$th"
    "$BIN" eval --config checkpoints/experiments/r2r_match_envdrop2_a2c/run-config.toml --data-dir "$DATA" \
        --checkpoint checkpoints/experiments/r2r_match_envdrop2_a2c/agent.safetensors \
        --split val_seen,val_unseen --exploit spectral --explore-gate 0.1 \
        --stop-threshold "$th" --out "$OUT/gate/r2r_match_envdrop2_a2c.$th"
done
# The travel cost (docs/RESULTS.md "A travel cost in the greedy choice"): val_seen, with and
# without the threshold; val_unseen at 0.1 as a check.
for c in 0.05 0.1 0.2 0.4; do
    for th in none 0.2; do
        "$BIN" eval --config checkpoints/published/r2r_match_envdrop_long2/run-config.toml --data-dir "$DATA" \
            --checkpoint checkpoints/published/r2r_match_envdrop_long2/agent.safetensors \
            --split val_seen --exploit spectral --explore-gate 0.1 --stop-threshold "$th" \
            --travel-cost "$c" --out "$OUT/travel/r2r_match_envdrop_long2.val_seen.$th.$c"
    done
done
"$BIN" eval --config checkpoints/published/r2r_match_envdrop_long2/run-config.toml --data-dir "$DATA" \
    --checkpoint checkpoints/published/r2r_match_envdrop_long2/agent.safetensors \
    --split val_unseen --exploit spectral --explore-gate 0.1 --stop-threshold 0.2 \
    --travel-cost 0.1 --out "$OUT/travel/r2r_match_envdrop_long2.val_unseen.0.2.0.1"
# Averaging long2's fine-tunes (docs/RESULTS.md "Averaging the fine-tunes").
L2=checkpoints/published/r2r_match_envdrop_long2/agent.safetensors
L3=checkpoints/experiments/r2r_match_envdrop_long3/ema.safetensors
A2C=checkpoints/experiments/r2r_match_envdrop2_a2c/agent.safetensors
BT=checkpoints/experiments/r2r_match_envdrop_bt/best.safetensors
mkdir -p "$OUT/soup"
python3 scripts/diagnose/average_weights.py "$OUT/soup/l2_l3.safetensors" "$L2" "$L3"
python3 scripts/diagnose/average_weights.py "$OUT/soup/l2_a2c.safetensors" "$L2" "$A2C"
python3 scripts/diagnose/average_weights.py "$OUT/soup/l2_l3_a2c.safetensors" "$L2" "$L3" "$A2C"
python3 scripts/diagnose/average_weights.py "$OUT/soup/l2_l3_a2c_bt.safetensors" "$L2" "$L3" "$A2C" "$BT"
for soup in l2_l3 l2_a2c l2_l3_a2c l2_l3_a2c_bt; do
    "$BIN" eval --config checkpoints/published/r2r_match_envdrop_long2/run-config.toml --data-dir "$DATA" \
        --checkpoint "$OUT/soup/$soup.safetensors" --split val_seen,val_unseen --exploit spectral \
        --explore-gate 0.1 --stop-threshold 0.2 --out "$OUT/soup/$soup"
done
# Back-translation (docs/RESULTS.md "Back-translation"): the agent trained on the speaker's
# paths (the run's final export; its best by val_seen is best.safetensors), at gate 0.1 with
# and without the threshold. The speaker and its file: configs/r2r_speaker.toml.
for th in none 0.2; do
    "$BIN" eval --config checkpoints/experiments/r2r_match_envdrop_bt/run-config.toml --data-dir "$DATA" \
        --checkpoint checkpoints/experiments/r2r_match_envdrop_bt/best.safetensors \
        --split val_seen,val_unseen --exploit spectral --explore-gate 0.1 \
        --stop-threshold "$th" --out "$OUT/gate/r2r_match_envdrop_bt.$th"
done
# Following the speaker (docs/RESULTS.md "Following the speaker"): the published agent on the
# speaker's instructions for val_seen's paths (needs the speaker, which is not committed: train
# it with configs/r2r_speaker.toml), on human ones shuffled between paths, and on the speaker's 3
# instructions for each of 10,000 new paths (checkpoints/speaker_r2r/aug_k3.json.gz), which the
# follower's filter turns into checkpoints/speaker_r2r/followed.json.gz.
F="$OUT/follow"
mkdir -p "$F"
P=checkpoints/published/r2r_match_envdrop_long2
FOLLOW=(--config "$P/run-config.toml" --data-dir "$DATA" --checkpoint "$P/agent.safetensors"
    --exploit spectral --explore-gate 0.1 --stop-threshold 0.2)
python3 scripts/diagnose/shuffle_instructions.py "$DATA/r2r/R2R_val_seen.json" "$F/shuffled_val_seen.json" 0
FILES="$F/shuffled_val_seen.json"
SPK=checkpoints/speaker_r2r/speaker.safetensors
if [ -f "$SPK" ]; then
    "$BIN" speaker write --config configs/r2r_speaker.toml --data-dir "$DATA" --speaker "$SPK" \
        --split val_seen --temperature 0 --out "$F/spk_greedy_val_seen.json"
    for t in 0.3 0.5 0.8; do
        "$BIN" speaker write --config configs/r2r_speaker.toml --data-dir "$DATA" --speaker "$SPK" \
            --split val_seen --per-path 3 --temperature "$t" --out "$F/spk_t${t/./}_val_seen.json"
        FILES="$FILES,$F/spk_t${t/./}_val_seen.json"
    done
    FILES="$FILES,$F/spk_greedy_val_seen.json"
else
    echo "skipped the speaker's val_seen instructions: no $SPK (configs/r2r_speaker.toml trains it)"
fi
"$BIN" eval "${FOLLOW[@]}" --split val_seen --episodes "$FILES" --out "$F/val_seen"
"$BIN" eval "${FOLLOW[@]}" --episodes checkpoints/speaker_r2r/aug_k3.json.gz --out "$F/aug_k3"
python3 scripts/filter_augmented.py checkpoints/speaker_r2r/aug_k3.json.gz \
    "$F/aug_k3/aug_k3.spectral.scores.jsonl" "$F/followed.json.gz" --min-ndtw 0.5
# The speaker's mask (docs/RESULTS.md "The speaker's mask"): the speaker retrained after the fix,
# every epoch kept (configs/r2r_speaker2.toml; not committed, 23 MB each: the config retrains
# them), followed by the published agent on val_seen's paths, greedy and sampled at 0.8.
S2=checkpoints/speaker_r2r2
if [ -f "$S2/epoch-6.safetensors" ]; then
    FILES2=""
    for e in 3 5 6; do
        "$BIN" speaker write --config configs/r2r_speaker2.toml --data-dir "$DATA" \
            --speaker "$S2/epoch-$e.safetensors" --split val_seen --temperature 0 \
            --out "$F/spk2_e${e}_greedy.json"
        "$BIN" speaker write --config configs/r2r_speaker2.toml --data-dir "$DATA" \
            --speaker "$S2/epoch-$e.safetensors" --split val_seen --per-path 3 --temperature 0.8 \
            --out "$F/spk2_e${e}_t08.json"
        FILES2="$FILES2${FILES2:+,}$F/spk2_e${e}_greedy.json,$F/spk2_e${e}_t08.json"
    done
    "$BIN" eval "${FOLLOW[@]}" --episodes "$FILES2" --out "$F/speaker2"
else
    echo "skipped the fixed speaker's epochs: no $S2/epoch-6.safetensors (configs/r2r_speaker2.toml trains them)"
fi
# The fixed speaker's 3 instructions for each of 10,000 new paths, followed and filtered
# (checkpoints/speaker_r2r2/followed.json.gz; configs/r2r_match_envdrop_btf2.toml).
"$BIN" eval "${FOLLOW[@]}" --episodes checkpoints/speaker_r2r2/aug_k3.json.gz --out "$F/aug_k3_2"
python3 scripts/filter_augmented.py checkpoints/speaker_r2r2/aug_k3.json.gz \
    "$F/aug_k3_2/aug_k3.spectral.scores.jsonl" "$F/followed2.json.gz" --min-ndtw 0.5

# The two fine-tunes on the fixed speaker's paths and the two fine-scale runs (their weights
# f16 exports), best by val_seen, checked on val_unseen (docs/RESULTS.md "The speaker's mask",
# "The fine-scale branch"); then what f16 costs the published agent ("Exports in f16").
for run in r2r_match_envdrop_bt2 r2r_match_envdrop_btf2 r2r_match_local r2r_match_local5; do
    "$BIN" eval --config "checkpoints/experiments/$run/run-config.toml" --data-dir "$DATA" \
        --checkpoint "checkpoints/experiments/$run/best.safetensors" \
        --split val_seen,val_unseen --exploit spectral --explore-gate 0.1 --stop-threshold 0.2 \
        --out "$OUT/gate/$run.0.2"
done
L2=checkpoints/published/r2r_match_envdrop_long2
mkdir -p "$OUT/f16"
"$BIN" export --checkpoint "$L2/agent.safetensors" --precision f16 --out "$OUT/f16/long2.safetensors"
"$BIN" eval --config "$L2/run-config.toml" --data-dir "$DATA" --checkpoint "$OUT/f16/long2.safetensors" \
    --split val_seen,val_unseen --exploit spectral --explore-gate 0.1 --stop-threshold 0.2 \
    --out "$OUT/f16/long2.0.2"

# The deeper agent from scratch against the chain's agents at the nearest update counts, val_seen
# (docs/RESULTS.md "DUET's depths from scratch"); its selected and its last average on both
# splits, the stop threshold on val_seen, the fit of 1,000 train episodes, and every policy.
for a in published/r2r_match:agent published/r2r_match_long:agent; do
    dir=checkpoints/${a%%:*}
    "$BIN" eval --config "$dir/run-config.toml" --data-dir "$DATA" --checkpoint "$dir/${a##*:}.safetensors" \
        --split val_seen --exploit spectral --explore-gate 0.1 --stop-threshold 0.2 --stop-rule best_stop \
        --out "$OUT/deep/$(basename "$dir")"
done
D=checkpoints/published/r2r_match_deep
DEEP=(--config "$D/run-config.toml" --data-dir "$DATA" --exploit spectral --explore-gate 0.1 --stop-rule best_stop)
for w in "$D/agent.safetensors" checkpoints/experiments/r2r_match_deep/ema.safetensors; do
    "$BIN" eval "${DEEP[@]}" --checkpoint "$w" --split val_seen,val_unseen --stop-threshold 0.2 \
        --out "$OUT/deep/$(basename "$w" .safetensors)"
done
for t in 0.1 0.3; do
    "$BIN" eval "${DEEP[@]}" --checkpoint "$D/agent.safetensors" --split val_seen --stop-threshold "$t" \
        --out "$OUT/deep/threshold$t"
done
"$BIN" eval "${DEEP[@]}" --checkpoint "$D/agent.safetensors" --split train,val_seen --limit 1000 \
    --stop-threshold 0.2 --out "$OUT/deep/train"
"$BIN" eval --config "$D/run-config.toml" --data-dir "$DATA" --checkpoint "$D/agent.safetensors" \
    --split val_seen,val_unseen --exploit all --explore-gate 0.1 --stop-threshold 0.2 \
    --out "$OUT/summary/r2r_match_deep.gate0.1"

# One more leg for the deep agent (docs/RESULTS.md "A fifth leg for the deep agent"), and
# ensembles of the published R2R agents ("Ensembles"): the deep agent and the chain's, with the
# fine-tune, on val_seen; the stop threshold swept on val_seen from one `here` and one
# `best_stop` evaluation; both splits at the members' threshold and at the swept one.
FT=checkpoints/experiments/r2r_match_deep_ft
"$BIN" eval --config "$FT/run-config.toml" --data-dir "$DATA" --checkpoint "$FT/best.safetensors" \
    --split val_seen,val_unseen --exploit spectral --explore-gate 0.1 --stop-threshold 0.2 \
    --out "$OUT/ensemble/ft"
C=checkpoints/published/r2r_match_envdrop_long2/agent.safetensors
ENS=(--config "$D/run-config.toml" --data-dir "$DATA" --explore-gate 0.1)
for m in "$C" "$C,$FT/best.safetensors" "$FT/best.safetensors" \
    "$C,checkpoints/published/r2r_match_envdrop_long/agent.safetensors"; do
    "$BIN" eval "${ENS[@]}" --checkpoint "$D/agent.safetensors" --ensemble "$m" --split val_seen \
        --exploit spectral --stop-threshold 0.2 --out "$OUT/ensemble/deep+$(echo "$m" | tr '/,' '_+')"
done
"$BIN" eval "${ENS[@]}" --checkpoint "$C" --ensemble "$FT/best.safetensors" --split val_seen \
    --exploit spectral --stop-threshold 0.2 --out "$OUT/ensemble/chain+ft"
for r in here best_stop; do
    "$BIN" eval "${ENS[@]}" --checkpoint "$D/agent.safetensors" --ensemble "$C" --split val_seen \
        --exploit spectral --stop-threshold none --stop-rule "$r" --out "$OUT/ensemble/sweep.$r"
done
python3 scripts/diagnose/stop_threshold.py "$DATA" "$OUT/ensemble/sweep.here" \
    "$OUT/ensemble/sweep.best_stop" val_seen spectral
for t in 0.2 0.25; do
    "$BIN" eval "${ENS[@]}" --checkpoint "$D/agent.safetensors" --ensemble "$C" \
        --split val_seen,val_unseen --exploit none,spectral --stop-threshold "$t" \
        --out "$OUT/ensemble/deep+chain.$t"
done
for g in 0.05 0.2; do
    "$BIN" eval --config "$D/run-config.toml" --data-dir "$DATA" --explore-gate "$g" \
        --checkpoint "$D/agent.safetensors" --ensemble "$C" --split val_seen --exploit spectral \
        --stop-threshold 0.25 --out "$OUT/ensemble/gate$g"
done
"$BIN" eval "${ENS[@]}" --checkpoint "$D/agent.safetensors" --ensemble "$C,$FT/best.safetensors" \
    --split val_unseen --exploit spectral --stop-threshold 0.2 --out "$OUT/ensemble/deep+chain+ft"

# A second seed of the deep recipe (docs/RESULTS.md "A second seed"): its selected
# average on both splits, then ensembles with it on val_seen, and on val_unseen the one declared
# before the run finished (deep + seed 1 + chain), which val_seen also picks.
S1=checkpoints/published/r2r_match_deep_s1
"$BIN" eval --config "$S1/run-config.toml" --data-dir "$DATA" --checkpoint "$S1/agent.safetensors" \
    --split val_seen,val_unseen --exploit spectral --explore-gate 0.1 --stop-threshold 0.2 \
    --out "$OUT/seed1/alone"
for m in "$S1/agent.safetensors" "$S1/agent.safetensors,$C" "$S1/agent.safetensors,$C,$FT/best.safetensors"; do
    "$BIN" eval "${ENS[@]}" --checkpoint "$D/agent.safetensors" --ensemble "$m" --split val_seen \
        --exploit spectral --stop-threshold 0.2 --out "$OUT/seed1/deep+$(echo "$m" | tr '/,' '_+')"
done
"$BIN" eval --config "$S1/run-config.toml" --data-dir "$DATA" --explore-gate 0.1 \
    --checkpoint "$S1/agent.safetensors" --ensemble "$C" --split val_seen \
    --exploit spectral --stop-threshold 0.2 --out "$OUT/seed1/s1+chain"
# val_seen picks the declared one (deep + seed 1 + chain); the two deep seeds alone beside it.
for m in "$S1/agent.safetensors,$C" "$S1/agent.safetensors"; do
    "$BIN" eval "${ENS[@]}" --checkpoint "$D/agent.safetensors" --ensemble "$m" --split val_unseen \
        --exploit spectral --stop-threshold 0.2 --out "$OUT/seed1/unseen.deep+$(echo "$m" | tr '/,' '_+')"
done

# The ensemble distilled into one agent (docs/RESULTS.md "Distilling the ensemble into one
# agent"): the published selection on both splits at the members' settings, every policy
# (the summary's table).
DI=checkpoints/published/r2r_match_distill
"$BIN" eval --config "$DI/run-config.toml" --data-dir "$DATA" --checkpoint "$DI/agent.safetensors" \
    --split val_seen,val_unseen --exploit all --explore-gate 0.1 --stop-threshold 0.2 \
    --out "$OUT/distill"

# REVERIE stage 3: the same agent trained on with a moving average of its weights
# (docs/RESULTS.md "Weight averaging").
"$BIN" eval --config checkpoints/published/reverie_match_ema/run-config.toml --data-dir "$DATA" \
    --checkpoint checkpoints/published/reverie_match_ema/agent.safetensors \
    --split val_seen,val_unseen --exploit all --out "$OUT/reverie_match_ema"
"$BIN" eval --config checkpoints/published/reverie_match_ema/run-config.toml --data-dir "$DATA" \
    --checkpoint checkpoints/published/reverie_match_ema/agent.safetensors \
    --split val_unseen --exploit none,spectral --blind --out "$OUT/blind/reverie_match_ema"

# The blindness check (docs/RESULTS.md "Blindness"): every view feature zeroed.
for policy in none spectral; do
    "$BIN" eval --config configs/r2r_dagger.toml --data-dir "$DATA" \
        --checkpoint checkpoints/published/r2r/agent.safetensors \
        --split val_unseen --exploit "$policy" --blind --out "$OUT/blind/r2r.$policy"
done
"$BIN" eval --config configs/reverie.toml --data-dir "$DATA" \
    --checkpoint checkpoints/published/reverie/agent.safetensors \
    --split val_unseen --exploit spectral --blind --out "$OUT/blind/reverie"
"$BIN" eval --config configs/r2r_objpos_dagger.toml --data-dir "$DATA" \
    --checkpoint checkpoints/experiments/r2r_objpos_dagger/agent.safetensors \
    --split val_seen,val_unseen --exploit all --blind --out "$OUT/blind/r2r_objpos"
"$BIN" eval --config checkpoints/experiments/r2r_objpos_envdrop/run-config.toml --data-dir "$DATA" \
    --checkpoint checkpoints/experiments/r2r_objpos_envdrop/agent.safetensors \
    --split val_unseen,val_seen --exploit none --blind --out "$OUT/blind/r2r_objpos_envdrop"
python3 scripts/diagnose/object_coverage.py "$DATA" "$OUT/object_coverage.md"
python3 scripts/diagnose/view_scale.py checkpoints/published/r2r/agent.safetensors "$DATA"

# Learning-free baselines of the same splits.
for dataset in r2r reverie; do
    for split in val_seen val_unseen; do
        for agent in random shortest; do
            echo "== baseline $agent $dataset $split"
            "$BIN" baseline --agent "$agent" --dataset "$dataset" --split "$split" \
                --data-dir "$DATA" --out "$OUT/baseline.$agent.$dataset.$split.json"
        done
    done
done

# Supplementary Fig. 7: S_nav against nDS on R2R train.
"$BIN" analyze nav-score --data-dir "$DATA" --split train --out "$OUT/nav-score"

# Issue 16: diagnosis and variants of the navigation score (the committed models are these), and
# exploitation with them by the word-match R2R agent.
"$BIN" analyze nav-score --data-dir "$DATA" --split train \
    --sources bbox,objpos,objpos+occlusion --tokens paper,rooms --out "$OUT/nav-score-variants"
for v in ordered_bbox rooms_occlusion rooms_occlusion_ordered learned_gated; do
    case $v in
        ordered_bbox) policies=spectral,learned ;;
        rooms_occlusion) policies=spectral,learned,spatial ;;
        *) policies=$([ $v = learned_gated ] && echo learned || echo spectral) ;;
    esac
    "$BIN" eval --config "configs/nav_score/$v.toml" --data-dir "$DATA" \
        --checkpoint checkpoints/published/r2r_match/agent.safetensors \
        --split val_seen,val_unseen --exploit "$policies" --out "$OUT/nav-score-eval/$v"
done
# The val_seen episodes where spectral exploitation turned a success into a failure, and two of
# them drawn (docs/figures/spectral_failure_*.svg).
F="$OUT/spectral-failures"
"$BIN" eval --config checkpoints/published/r2r_match/run-config.toml --data-dir "$DATA" \
    --checkpoint checkpoints/published/r2r_match/agent.safetensors \
    --split val_seen --exploit spectral,none --out "$F/eval"
cp checkpoints/published/r2r_match/run-config.toml "$F/config.toml"
python3 scripts/diagnose/spectral_failures.py "$DATA" "$F/eval" > "$F/list.txt"
for e in 1802_2 6100_0; do
    "$BIN" viz --run "$F" --episode "$e" --exploit spectral --data-dir "$DATA" \
        --out "$F/spectral_failure_$e.svg"
done
