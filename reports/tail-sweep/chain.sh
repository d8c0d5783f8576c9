#!/bin/bash
# One task-seed chain of the tail-sweep screen (research/experiments/tail-sweep-2026-12-22.md):
# dvc.yaml's stage commands for make_queries, label, fit_reward, sweep and evaluate at Omega_H 1.
set -euo pipefail
t=$1; s=$2
export PATH=/work/main/.venv/bin:$PATH OMP_NUM_THREADS=1 MUJOCO_GL=egl
cd /work/run30
mkdir -p logs
{
python -m stages.cli make-queries --params params.yaml --task $t --seed $s --rollouts data/rollouts/$t-$s.npz --out data/queries/$t-$s.parquet --metrics reports/metrics/make_queries/$t-$s.json
python -m stages.cli label make --params params.yaml --task $t --seed $s --rollouts data/rollouts/$t-$s.npz --queries data/queries/$t-$s.parquet --human data/human/$t --out data/labels/$t-$s --labels-file labels.parquet --metrics reports/metrics/label/$t-$s.json
python -m stages.cli fit-reward --params params.yaml --task $t --seed $s --rollouts data/rollouts/$t-$s.npz --queries data/queries/$t-$s.parquet --labels data/labels/$t-$s/labels.parquet --baseline data/baseline/$t-$s --out data/reward/$t-$s.pt --out-beta data/reward_beta/$t-$s.pt --metrics reports/metrics/fit_reward/$t-$s.json
python -m stages.cli sweep --params params.yaml --task $t --omega-human 1.0 --seed $s --baseline data/baseline/$t-$s --reward data/reward/$t-$s.pt --reward-beta data/reward_beta/$t-$s.pt --rollouts data/rollouts/$t-$s.npz --queries data/queries/$t-$s.parquet --labels data/labels/$t-$s/labels.parquet --out data/sweep/$t-1.0-$s --curve reports/plots/sweep/$t-1.0-$s.tsv --metrics reports/metrics/sweep/$t-1.0-$s.json
python -m stages.cli evaluate --params params.yaml --task $t --omega-human 1.0 --seed $s --policy data/sweep/$t-1.0-$s --reward data/reward/$t-$s.pt --reward-beta data/reward_beta/$t-$s.pt --metrics reports/metrics/evaluate/$t-1.0-$s.json --recording /tmp/tail-$t-$s.rrd --filmstrip /tmp/tail-$t-$s.png --clip /tmp/tail-$t-$s.mp4
} > logs/$t-$s.log 2>&1
echo "$t-$s done $(date -u +%H:%M:%S)"
