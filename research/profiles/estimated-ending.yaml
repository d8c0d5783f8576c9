# Screen (research/experiments/ending-transition-2026-12-25.md): pi_beta on R^_beta learned
# online from the error-free heuristic teacher, the ending paid once on the terminal transition.
# Compose it over params.yaml in a copy and run train_baseline and evaluate_baseline only.
profile: estimated-ending
tasks: [lunar, hopper]
seeds: [0, 1, 2]
task:
  lunar: {baseline_reward: estimated}
  hopper: {baseline_reward: estimated}
reward_model: {ending: transition}
