# The ending-tail-gamma lever on main's code (research/experiments/ending-tail-gamma-2026-12-25.md
# ran it at 9a81466): pi_beta on R^_beta with transition endings, 20% tail windows in R^_beta's
# queries and LunarLander's discount 0.99. Compose it over params.yaml in a copy and run
# `prefpipe repro --jobs 2 evaluate_baseline@lunar-<seed> ...`.
profile: estimated-ending-tail-gamma
tasks: [lunar]
seeds: [0, 1, 2, 3, 4]
task:
  lunar: {baseline_reward: estimated, ppo: {gamma: 0.99}}
reward_model: {ending: transition}
baseline: {tail_fraction: 0.2}
