# Screen (research/experiments/ending-transition-tail-2026-12-25.md): estimated-ending with 20%
# of R^_beta's queries a tail window against a live one. Runs at revision 9a81466's code.
profile: estimated-ending-tail
tasks: [lunar, hopper]
seeds: [0, 1, 2]
task:
  lunar: {baseline_reward: estimated}
  hopper: {baseline_reward: estimated}
reward_model: {ending: transition}
baseline: {tail_fraction: 0.2}
