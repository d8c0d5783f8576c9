# Check-5 screen (issue 9: "a competent pi_beta"; research/experiments/estimated-schedule-2026-12-22.md):
# profiles/estimated-baseline.yaml with R^_beta's online queries spread over all of training and
# chosen by ensemble disagreement among 10x candidates, as Christiano et al. 2017 and B-Pref do
# (research/experiments/check5-literature-2026-12-22.md): 200 on the random policy's episodes, then
# 38 every 25k steps, up to 1,400 (the paper's count), where the default stops at 1,000 by 400k.
# Only train_baseline and evaluate_baseline matter: compose it into a copy's params.yaml and run
# `prefpipe repro --jobs 2 evaluate_baseline@lunar-{0,1,2} evaluate_baseline@hopper-{0,1,2}`.
profile: estimated-schedule
tasks: [lunar, hopper]
seeds: [0, 1, 2]
task:
  lunar: {baseline_reward: estimated}
  hopper: {baseline_reward: estimated}
baseline:
  online: {queries_per_update: 38, max_queries: 1400, selection: disagreement, candidates: 10}
