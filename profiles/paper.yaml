# Paper profile (Marta et al., Sec. V): baseline 1M steps, 500k per Omega policy, 3 seeds,
# 100 initial queries on pi_beta then 20 every 20k steps up to 300 (Lunar), 1400 queries for
# the baseline from scratch. Hours on 2 cores: `make repro PROFILE=paper`.
# An overlay: only the keys that differ from params.yaml (prefpipe.profiles.compose merges them).
profile: paper
seeds: [0, 1, 2]
task:
  lunar:
    baseline_steps: 1000000
    sweep_steps: 500000
    preference_weight: 1.0   # R_H = R_beta + 1.0 * R_p
    baseline_reward: estimated
  social_nav:
    baseline_steps: 1000000
    sweep_steps: 500000
    # baseline_reward: env as in params.yaml (the paper's social-navigation baseline)
  hopper:
    baseline_steps: 1000000
    sweep_steps: 500000
    baseline_reward: estimated
baseline:
  online: {update_every_steps: 40000, max_queries: 1400}
scratch: {tasks: [lunar, hopper]}   # Q3: preference RL from scratch on R_H alone
rollouts: {deterministic: false}
queries: {n_queries: 100, rounds: 1}
sweep:
  online: {max_queries: 300}
audit: {episodes: 10}
