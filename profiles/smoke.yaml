# Tiny profile for the end-to-end test: every stage runs, nothing learns much (about a minute).
# Every key the stages declare in dvc.yaml must be present (DVC tracks them), so this is a full
# params file: `cp profiles/smoke.yaml params.yaml && dvc repro`.
profile: smoke
tasks: [lunar, social_nav, hopper]
seeds: [0]
omegas:
  - {beta: 1.0, human: 0.0}
  - {beta: 0.0, human: 1.0}
task:
  lunar:
    ppo: {n_envs: 2, n_steps: 128, batch_size: 64, n_epochs: 1, learning_rate: 3.0e-4,
          gamma: 0.999, gae_lambda: 0.98, ent_coef: 0.01, clip_range: 0.2, net_arch: [16, 16],
          normalize_obs: false}
    baseline_steps: 512
    sweep_steps: 512
    segment_length: 10
    clip_fps: 10
    preference_weight: 1.0
    tie_threshold: 0.5
    env_kwargs: {}
  social_nav:
    ppo: {n_envs: 2, n_steps: 128, batch_size: 64, n_epochs: 1, learning_rate: 3.0e-4,
          gamma: 0.99, gae_lambda: 0.95, ent_coef: 0.0, clip_range: 0.2, net_arch: [16, 16],
          normalize_obs: false}
    baseline_steps: 512
    sweep_steps: 512
    segment_length: 10
    clip_fps: 10
    preference_weight: 0.25
    tie_threshold: 0.1
    env_kwargs: {}
  hopper:
    ppo: {n_envs: 2, n_steps: 128, batch_size: 64, n_epochs: 1, learning_rate: 3.0e-4,
          gamma: 0.99, gae_lambda: 0.95, ent_coef: 0.0, clip_range: 0.2, net_arch: [16, 16],
          normalize_obs: true}
    baseline_steps: 512
    sweep_steps: 512
    segment_length: 10
    clip_fps: 10
    preference_weight: 5.0
    tie_threshold: 0.1
    env_kwargs: {}
baseline:
  reward: estimated
  seed: 0
  initial_queries: 10
  online: {enabled: true, queries_per_update: 5, update_every_steps: 256, max_queries: 20}
reward_model:
  hidden: [16, 16]
  ensemble_size: 2
  epochs: 2
  refit_epochs: 1
  batch_size: 32
  learning_rate: 3.0e-4
  weight_decay: 1.0e-5
  val_fraction: 0.2
  noise_prob: 0.1
  seed: 0
rollouts: {episodes: 3, seed: 1000, deterministic: false}
queries: {n_queries: 20, rounds: 2, seed: 0}
label: {source: oracle, error_rate: 0.1, seed: 0}
sweep:
  online: {enabled: true, queries_per_update: 5, update_every_steps: 256, max_queries: 30}
human:
  aggregate: majority        # majority | mean: several workers' answers -> one label
  render_rounds: [0]         # rounds whose clips and MTurk HIT files are produced
  base_url: "https://example.com/prefpipe-clips"   # where you host the clips for MTurk
  instructions: >-
    Watch both clips. Which robot behaves the way you prefer? Choose left or right; choose
    can't tell if they seem equally good, and not comparable if the two clips show situations
    too different to compare.
evaluate: {episodes: 2, seed: 10000, deterministic: true, record_episodes: 1}
