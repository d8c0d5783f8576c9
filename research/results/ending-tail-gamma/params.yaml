profile: estimated-ending-tail-gamma
tasks:
- lunar
- hopper
seeds:
- 0
- 1
- 2
omegas:
- 0.0
- 0.25
- 0.5
- 0.75
- 1.0
task:
  lunar:
    ppo:
      n_envs: 16
      n_steps: 1024
      batch_size: 64
      n_epochs: 4
      learning_rate: 0.0003
      gamma: 0.99
      gae_lambda: 0.98
      ent_coef: 0.01
      clip_range: 0.2
      net_arch:
      - 128
      - 128
      normalize_obs: false
    baseline_steps: 800000
    sweep_steps: 200000
    segment_length: 50
    clip_fps: 20
    clip_every: 1
    preference_weight: 4.0
    tie_threshold: 0.5
    noise_hold: 1
    env_kwargs: {}
    baseline_reward: estimated
    label_source: oracle
    filmstrip_every: 40
    absorbing_cap: false
    sweep_online: {}
  social_nav:
    ppo:
      n_envs: 4
      n_steps: 2048
      batch_size: 64
      n_epochs: 10
      learning_rate: 0.0003
      gamma: 0.99
      gae_lambda: 0.95
      ent_coef: 0.0
      clip_range: 0.2
      net_arch:
      - 128
      - 128
      normalize_obs: false
    baseline_steps: 300000
    sweep_steps: 200000
    segment_length: 25
    clip_fps: 10
    clip_every: 1
    preference_weight: 3.0
    tie_threshold: 0.1
    noise_hold: 25
    env_kwargs: {}
    baseline_reward: env
    label_source: oracle
    filmstrip_every: 20
    absorbing_cap: false
    sweep_online: {}
  hopper:
    ppo:
      n_envs: 16
      n_steps: 256
      batch_size: 128
      n_epochs: 10
      learning_rate: 0.0003
      gamma: 0.99
      gae_lambda: 0.95
      ent_coef: 0.0
      clip_range: 0.2
      net_arch:
      - 128
      - 128
      normalize_obs: true
    baseline_steps: 800000
    sweep_steps: 200000
    segment_length: 100
    clip_fps: 50
    clip_every: 4
    preference_weight: 20.0
    tie_threshold: 1.0
    noise_hold: 1
    env_kwargs: {}
    baseline_reward: estimated
    label_source: oracle
    filmstrip_every: 50
    absorbing_cap: false
    sweep_online: {}
baseline:
  initial_queries: 200
  online:
    enabled: true
    queries_per_update: 50
    update_every_steps: 25000
    max_queries: 1000
    selection: uniform
    candidates: 1
    deterministic_share: 0.0
  tail_fraction: 0.2
scratch:
  tasks: []
  initial_queries: 100
  online:
    enabled: true
    queries_per_update: 50
    update_every_steps: 25000
    max_queries: 1400
    selection: uniform
    candidates: 1
    deterministic_share: 0.0
  tail_fraction: 0.0
reward_model:
  hidden:
  - 256
  - 256
  - 256
  ensemble_size: 3
  epochs: 30
  refit_epochs: 3
  batch_size: 32
  learning_rate: 0.0003
  weight_decay: 1.0e-05
  val_fraction: 0.2
  noise_prob: 0.1
  beta_refit_queries: 600
  seed: 0
  ending: transition
  bfloat16: false
rollouts:
  episodes: 60
  seed: 1000
  deterministic: true
  action_noise:
  - 0.0
  - 1.0
queries:
  n_queries: 300
  rounds: 3
  seed: 0
  end_fraction: 0.2
  tail_fraction: 0.2
  pairing: same_time
  episode_uniform: true
label:
  seed: 0
  teacher: oracle
  teachers:
    oracle:
      beta: null
      gamma: 1.0
      mistake: 0.1
      skip: 0.0
      equal: null
    stochastic:
      beta: 1.0
      gamma: 1.0
      mistake: 0.0
      skip: 0.0
      equal: 0.0
    myopic:
      beta: null
      gamma: 0.9
      mistake: 0.0
      skip: 0.0
      equal: 0.0
    skip:
      beta: null
      gamma: 1.0
      mistake: 0.0
      skip: 0.1
      equal: 0.0
    equal:
      beta: null
      gamma: 1.0
      mistake: 0.0
      skip: 0.0
      equal: 0.1
    mistake:
      beta: null
      gamma: 1.0
      mistake: 0.1
      skip: 0.0
      equal: 0.0
sweep:
  online:
    enabled: true
    queries_per_update: 20
    update_every_steps: 20000
    max_queries: 400
    selection: uniform
    candidates: 1
    deterministic_share: 0.0
  standardize: true
  critic_warmup_steps: 49152
  pessimism: 0.0
human:
  aggregate: majority
  render_rounds:
  - 0
  base_url: https://example.com/prefpipe-clips
  instructions: Watch both clips. Which robot behaves the way you prefer? Choose left or right; choose
    can't tell if they seem equally good, and not comparable if the two clips show situations too different
    to compare.
  seed: 0
evaluate:
  episodes: 50
  seed: 10000
  deterministic: true
audit:
  episodes: 5
  seed: 20000
  pairs: 1000
report:
  queries_level: 0.9
  queries_keep: 0.8
  queries_window: 20
