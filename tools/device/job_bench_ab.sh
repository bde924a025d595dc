#!/usr/bin/env bash
# Throughput of two code versions in one device call, on one card: bench.py at NE envs (env step,
# raw physics, teacher and student iterations) for the reference tree in .bench_ref (carried, or
# left by an earlier call on this warm machine in /tmp/bench_ref) and for this tree, one after the
# other. Prepare the reference here once (an old commit, code only, ~2 MB):
#   git worktree add --detach .bench_ref REF && rm -rf .bench_ref/docs .bench_ref/resources/{teachers,students}
#   echo /.bench_ref/ >> .git/info/exclude
# then carry [".devbundle/p2", ".bench_ref"] with:  bash .devbundle/p2/recv.sh && bash tools/device/job_bench_ab.sh
# NEW_DIR=.bench_new (a carried copy of another tree, prepared the same way) benches that tree instead of this one.
set -u
export PYTHONUNBUFFERED=1
NE=${NE:-8192}
# TEACHER_VARIANTS=paper_update times the teacher under the paper's update (a tree without that variant fails)
ARGS=(--num_envs "$NE" --graph_scope env --steps 30 --iterations --iter_envs "$NE" --student_variants default
      --teacher_variants ${TEACHER_VARIANTS:-default})
nvidia-smi --query-gpu=name --format=csv,noheader
[[ -d .bench_ref ]] && rm -rf /tmp/bench_ref && cp -r .bench_ref /tmp/bench_ref
[[ -d /tmp/bench_ref ]] || { echo "no reference tree (.bench_ref)" >&2; exit 2; }
for side in ref new; do
  dir=$([[ $side == ref ]] && echo /tmp/bench_ref || realpath "${NEW_DIR:-.}")
  echo "== $side: $([[ -e $dir/.git ]] && git -C "$dir" rev-parse --short HEAD || echo "$dir")"
  (cd "$dir" && PYTHONPATH=/tmp/site:. timeout "${SIDE_S:-270}" python bench.py "${ARGS[@]}" --out "$OUT/bench_$side.json") \
    > "$OUT/bench_$side.log" 2>&1
  tail -25 "$OUT/bench_$side.log"
done
