# Tiny profile for the end-to-end tests: every stage runs, nothing learns much (about a minute).
# An overlay: only the keys that differ from params.yaml (prefpipe.profiles.compose merges them).
profile: smoke
omegas: [0.0, 1.0]
task:
  lunar:
    ppo: {n_envs: 2, n_steps: 128, n_epochs: 1, net_arch: [16, 16]}
    baseline_steps: 512
    sweep_steps: 512
    segment_length: 10
    clip_fps: 10
    preference_weight: 1.0
    baseline_reward: estimated
  social_nav:
    ppo: {n_envs: 2, n_steps: 128, n_epochs: 1, net_arch: [16, 16]}
    baseline_steps: 512
    sweep_steps: 512
    segment_length: 10
    preference_weight: 0.25
    noise_hold: 10           # one segment, as in params.yaml
    baseline_reward: estimated
  hopper:
    ppo: {n_envs: 2, n_steps: 128, batch_size: 64, n_epochs: 1, net_arch: [16, 16]}
    baseline_steps: 512
    sweep_steps: 512
    segment_length: 10
    clip_fps: 10
    tie_threshold: 0.1
    baseline_reward: estimated
baseline:
  initial_queries: 10
  online: {queries_per_update: 5, update_every_steps: 256, max_queries: 20, selection: entropy,
           candidates: 2}
scratch:
  tasks: [lunar, hopper]
  initial_queries: 10
  online: {queries_per_update: 5, update_every_steps: 256, max_queries: 20,
           selection: disagreement, candidates: 2}
reward_model: {hidden: [16, 16], ensemble_size: 2, epochs: 2, refit_epochs: 1, beta_refit_queries: 5}
rollouts: {episodes: 2, deterministic: false, action_noise: [0.0, 0.5]}
queries: {n_queries: 20, rounds: 2, end_fraction: 0.3}
sweep:
  online: {queries_per_update: 5, update_every_steps: 256, max_queries: 30,
           selection: disagreement, candidates: 3}
  critic_warmup_steps: 256
evaluate: {episodes: 2}
audit: {episodes: 1, pairs: 100}
