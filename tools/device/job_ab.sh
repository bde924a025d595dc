#!/usr/bin/env bash
# One device call for the actuator A/B (docs/actuators.md), after the bundle is unpacked: the runs of
# job_multi.sh side by side for TRAIN_S seconds (resumed where they exist), then job_eval.sh, then
# everything but the checkpoints in one results.tar ($OUT takes at most 8 files).
#   cd /tmp/w && TRAIN_S=380 VX="1.0" bash tools/device/job_ab.sh
set -u
T0=$(date +%s) BUDGET=${TRAIN_S:-380} bash tools/device/job_multi.sh
VX=${VX:-1.0} bash tools/device/job_eval.sh
cd "$OUT" && tar -cf results.tar ./*_run.tar.xz eval.tar.xz 2>/dev/null && rm -f ./*_run.tar.xz eval.tar.xz
ls -la "$OUT"
