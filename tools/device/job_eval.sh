#!/usr/bin/env bash
# After job_multi.sh on the same warm GPU machine: the `sym` bench variant, then evaluate.py over
# the runs it trained and the shipped teacher, at the CPU sessions' setting (768 robots, 300 steps,
# levels 0 2 4 6, --split_types: docs/results.md "Session 34") and at 4096 robots over one episode.
#   EVAL_RUNS="s30s s36f" BENCH=1 bash tools/device/job_eval.sh
# Writes $OUT/bench_sym.json and $OUT/eval.tar.xz (eval768/ and eval4096/: results.json + table.md each).
# DEVICE=cpu NE_SMALL=8 NE_BIG=8 STEPS=10 STEPS_BIG=10 BENCH_NE=8 tries it on a CPU.
set -u
export PYTHONPATH=/tmp/site
export PYTHONUNBUFFERED=1
LOGS=/tmp/logs
EVAL_RUNS=${EVAL_RUNS:-"s30s s36f"}
DEVICE=${DEVICE:-cuda:0}
EV=/tmp/eval; rm -rf "$EV"; mkdir -p "$EV"
runs=(--run shipped=resources/teachers/casbot_teacher)
for r in $EVAL_RUNS; do [[ -f $LOGS/casbot_teacher/$r/config.json ]] && runs+=(--run "$r=$LOGS/casbot_teacher/$r"); done
if [[ ${BENCH:-1} == 1 ]]; then
  echo "$(date +%T) bench (sym variants)"
  python bench.py --num_envs "${BENCH_NE:-8192}" --graph_scope env --steps 30 --iterations --iter_envs "${BENCH_NE:-8192}" \
    --teacher_variants default sym --student_variants default graph+bf16 sym+graph+bf16 \
    --device "$DEVICE" --out "$OUT/bench_sym.json" > /tmp/bench_sym.log 2>&1
  grep -vE "load on device|^Module" /tmp/bench_sym.log | tail -25
  # the carried Warp cache (tools/device/warp_aot_cache.py) at work: modules loaded against compiled here
  echo "warp modules on $DEVICE: $(grep -c "load on device '$DEVICE'.*(cached)" /tmp/bench_sym.log) cached," \
    "$(grep -c "load on device '$DEVICE'.*(compiled)" /tmp/bench_sym.log) compiled"
fi
echo "$(date +%T) evaluate ${runs[*]}"
python evaluate.py "${runs[@]}" --num_envs "${NE_SMALL:-768}" --steps "${STEPS:-300}" --levels 0 2 4 6 \
  --split_types --device "$DEVICE" --out "$EV/eval768" 2>&1 | tail -30
if [[ ${EVAL_BIG:-1} == 1 ]]; then
  python evaluate.py "${runs[@]}" --num_envs "${NE_BIG:-4096}" --steps "${STEPS_BIG:-1000}" --levels 0 2 4 6 \
    --split_types --device "$DEVICE" --out "$EV/eval4096" 2>&1 | tail -30
fi
# one file back ($OUT holds 8): the tables and results.json; the PNGs stay here (redraw them where the
# file lands: python evaluate.py --from_results eval768/results.json)
tar -C "$EV" --exclude='*.png' -cJf "$OUT/eval.tar.xz" .
echo "$(date +%T) done"
