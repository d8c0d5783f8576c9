# Check-5 profile (issue 9: "a competent pi_beta"): pi_beta trained on R^_beta learned online
# from the error-free heuristic teacher (task.<name>.baseline_reward: estimated, the paper's
# choice for LunarLander and Hopper), at three run seeds. Only train_baseline and
# evaluate_baseline matter here: compose it into a copy's params.yaml and run
# `prefpipe repro --jobs 2 evaluate_baseline@lunar-{0,1,2} evaluate_baseline@hopper-{0,1,2}`.
# Committed results: reports/estimated-baseline/ (its RUN.md says how they were run).
# Measured variants: research/experiments/estimated-baseline-2026-12-16.md.
profile: estimated-baseline
tasks: [lunar, hopper]
seeds: [0, 1, 2]
task:
  lunar: {baseline_reward: estimated}
  hopper: {baseline_reward: estimated}
