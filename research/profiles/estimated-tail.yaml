# Check-5 screen (issue 9: "a competent pi_beta"; research/experiments/estimated-tail-2026-12-22.md):
# profiles/estimated-baseline.yaml with 20% of R^_beta's online queries pitting an ended
# episode's tail window (its final state held still, every step absorbing) against a live window
# of another episode at the same step (baseline.tail_fraction; prefpipe.pairs), so that the fit
# sees "ended here" against "still going" and not only next to the ending's own steps.
# Only train_baseline and evaluate_baseline matter: compose it into a copy's params.yaml and run
# `prefpipe repro --jobs 2 evaluate_baseline@lunar-{0,1,2} evaluate_baseline@hopper-{0,1,2}`.
profile: estimated-tail
tasks: [lunar, hopper]
seeds: [0, 1, 2]
task:
  lunar: {baseline_reward: estimated}
  hopper: {baseline_reward: estimated}
baseline: {tail_fraction: 0.2}
