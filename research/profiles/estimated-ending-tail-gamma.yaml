# Screen (research/experiments/ending-tail-gamma-2026-12-25.md): estimated-ending-tail with
# LunarLander's PPO discount 0.99. Runs at revision 9a81466's code.
profile: estimated-ending-tail-gamma
tasks: [lunar, hopper]
seeds: [0, 1, 2]
task:
  lunar: {baseline_reward: estimated, ppo: {gamma: 0.99}}
  hopper: {baseline_reward: estimated}
reward_model: {ending: transition}
baseline: {tail_fraction: 0.2}
