#!/usr/bin/env bash
# After job_multi.sh on the same warm GPU machine: gait health of the trained runs and the shipped
# teacher under held forward commands (evaluate.py --held: nominal robot, level 0), then
# evaluate.py over the rough-terrain runs (4096 robots over the 4 types, levels 0-9, commands
# U[-1.5, 1.5] m/s, one 20 s episode: the bar of docs/actuators.md).
#   EVAL_RUNS="ab_stiff_src_rough ab_fullcmd_rough" ROUGH="ab_fullcmd_rough" bash tools/device/job_eval.sh
# Writes $OUT/eval.tar.xz (held/held.json + held.md, eval4096/results.json + table.md).
# DEVICE=cpu NE_HELD=4 STEPS_HELD=60 NE_BIG=8 STEPS_BIG=10 tries it on a CPU.
set -u
export PYTHONPATH=/tmp/site:.
export PYTHONUNBUFFERED=1
LOGS=${LOGS:-/tmp/logs}
EVAL_RUNS=${EVAL_RUNS:-"ab_stiff_src_rough ab_fullcmd_rough"}
ROUGH=${ROUGH:-"ab_fullcmd_rough"}
DEVICE=${DEVICE:-cuda:0}
EV=/tmp/eval; rm -rf "$EV"; mkdir -p "$EV"
held=(--run shipped=resources/teachers/casbot_teacher)
for r in $EVAL_RUNS; do [[ -f $LOGS/casbot_teacher/$r/config.json ]] && held+=(--run "$r=$LOGS/casbot_teacher/$r"); done
echo "$(date +%T) held commands: ${held[*]}"
python evaluate.py "${held[@]}" --held ${VX:-0.5 1.0 1.5} --device "$DEVICE" --num_envs "${NE_HELD:-64}" \
  --steps "${STEPS_HELD:-300}" --out "$EV/held" 2>/tmp/held.err | grep -E "^\|"
grep -E "Error|error" /tmp/held.err | tail -3
runs=()
for r in $ROUGH; do [[ -f $LOGS/casbot_teacher/$r/config.json ]] && runs+=(--run "$r=$LOGS/casbot_teacher/$r"); done
if [[ ${#runs[@]} -gt 0 ]]; then
  echo "$(date +%T) evaluate ${runs[*]}"
  python evaluate.py "${runs[@]}" --num_envs "${NE_BIG:-4096}" --steps "${STEPS_BIG:-1000}" --levels 0 1 2 3 4 5 6 7 8 9 \
    --device "$DEVICE" --out "$EV/eval4096" 2>&1 | grep -vE "load on device|^Module" | tail -30
fi
# one file back ($OUT holds 8): the tables and results.json (redraw the PNGs where the file lands:
# python evaluate.py --from_results eval4096/results.json)
tar -C "$EV" --exclude='*.png' -cJf "$OUT/eval.tar.xz" .
echo "$(date +%T) done"
