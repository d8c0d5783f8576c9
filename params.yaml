# Default profile: what `make repro` runs: LunarLander, social navigation and Hopper (see README
# for its cost). Every key is required (no defaults in prefpipe/config.py). profiles/<name>.yaml
# hold only the keys in which other profiles differ from this file: `make repro PROFILE=<name>`.
profile: default             # this profile's name (profiles/<name>.yaml; the report shows it)
tasks: [lunar, social_nav, hopper]   # the tasks every stage runs (each needs task.<name> below)
seeds: [0]                   # run seeds: each its own pi_beta, queries, labels and reward fits
omegas: [0.0, 0.25, 0.5, 0.75, 1.0]   # Omega_H of each sweep policy; Omega_beta = 1 - Omega_H
# Per task. ppo: Stable-Baselines3 PPO's arguments of these names; net_arch: the actor's and the
# critic's hidden sizes; normalize_obs: VecNormalize on observations (rewards never normalized).
task:
  lunar:
    # RL-Zoo's LunarLanderContinuous PPO settings; actor and critic 128-128 (paper Sec. V-A).
    ppo: {n_envs: 16, n_steps: 1024, batch_size: 64, n_epochs: 4, learning_rate: 3.0e-4,
          gamma: 0.999, gae_lambda: 0.98, ent_coef: 0.01, clip_range: 0.2,
          net_arch: [128, 128], normalize_obs: false}
    baseline_steps: 800000   # env steps of pi_beta's training (train_baseline; scratch's too)
    sweep_steps: 200000      # env steps of each Omega policy, bootstrapped from pi_beta
    segment_length: 50       # steps per segment (1 s at the env's 50 fps)
    clip_fps: 20             # env steps a second in the query clips: 2.5 s a clip (slowed down)
    clip_every: 1            # the clips show every n-th step: here every step is a frame
    # R_H = R_beta + 4.0 * R_p, the oracle's reward. At weight 2, R^_H ordered the pairs R_p
    # decides no better than chance (audit 0.30); at 4, 0.90-0.92 (research: reward-audit).
    preference_weight: 4.0
    tie_threshold: 0.5       # |R_H(a) - R_H(b)| below this: the oracle answers (0.5, 0.5)
    noise_hold: 1            # rollouts' action noise: a fresh draw every step
    env_kwargs: {}           # keyword arguments for gymnasium.make, over the task's own
    baseline_reward: env     # pi_beta's reward: env (R_beta) | estimated (R^_beta; see baseline)
    label_source: oracle     # oracle | human (answers in data/human/<task>/)
    filmstrip_every: 40      # the report's filmstrips show every 40th step (0.8 s)
  social_nav:
    # SB3's default PPO settings, 4 envs; actor and critic 128-128 (paper Sec. V-A).
    ppo: {n_envs: 4, n_steps: 2048, batch_size: 64, n_epochs: 10, learning_rate: 3.0e-4,
          gamma: 0.99, gae_lambda: 0.95, ent_coef: 0.0, clip_range: 0.2,
          net_arch: [128, 128], normalize_obs: false}
    baseline_steps: 300000   # env steps of pi_beta's training
    # env steps of each Omega policy: 200k passed checks 1-5 at seeds 0-2, 100k 2, 3 and 5
    # (the paper: 500k; research: social-sweep-steps)
    sweep_steps: 200000
    segment_length: 25       # 2.5 s at dt = 0.1 s
    clip_fps: 10             # real time: clips of 2.5 s
    clip_every: 1            # every step is a frame
    # R_H = R_beta + 3.0 * sfm_intensity per step: R_p decides a third of the strict labels
    # (1.0: 17%, too few to teach it; research: social-nav).
    preference_weight: 3.0
    tie_threshold: 0.1       # |R_H(a) - R_H(b)| below this: (0.5, 0.5)
    noise_hold: 25           # one segment: noise drawn per step averages out over a segment
    env_kwargs: {}           # keyword arguments for gymnasium.make
    baseline_reward: env     # env | estimated
    label_source: oracle     # oracle | human
    filmstrip_every: 20      # 2 s
  hopper:
    # 16 envs x 256 steps, VecNormalize on observations, 128-128 as the paper. Batch 128 x 10
    # epochs (512 x 5 gave 8x fewer gradient steps): pi_beta's return 1,258-3,700 at seeds 0-2
    # instead of 609-2,169, at 1.65x the training time (research: hopper-ppo).
    ppo: {n_envs: 16, n_steps: 256, batch_size: 128, n_epochs: 10, learning_rate: 3.0e-4,
          gamma: 0.99, gae_lambda: 0.95, ent_coef: 0.0, clip_range: 0.2,
          net_arch: [128, 128], normalize_obs: true}
    baseline_steps: 800000   # env steps of pi_beta's training
    sweep_steps: 200000      # env steps of each Omega policy
    segment_length: 100      # 0.8 s at the env's 125 Hz: two or three hops
    clip_fps: 50             # clips of 2 s for a human (slowed down)
    clip_every: 4            # 12.5 frames a second: MuJoCo frames cost 80 ms each (EGL on a CPU)
    # R_H = R_beta + 20.0 * height above 1.25 m (capped at 0.5 m). At weight 5 R_p decided 5-9%
    # of the strict labels; 20 passed checks 1-4 at fresh seeds 5-9 (research: hopper-fresh).
    preference_weight: 20.0
    tie_threshold: 1.0       # |R_H(a) - R_H(b)| below this: (0.5, 0.5)
    noise_hold: 1            # a fresh action-noise draw every step
    env_kwargs: {}           # keyword arguments for gymnasium.make
    baseline_reward: env     # env | estimated
    label_source: oracle     # oracle | human
    filmstrip_every: 50      # 0.4 s
# How pi_beta learns R^_beta online where a task's baseline_reward is estimated (the paper's
# choice for lunar and hopper; see profiles/paper.yaml): PPO on R^_beta, fitted to a 0%-error
# oracle on R_beta. With env, pi_beta trains on R_beta and these keys are not read.
baseline:
  initial_queries: 200       # queries labelled on the random initial policy's episodes
  online:                    # then more queries on the policy's latest episodes as it trains
    enabled: true            # false: the initial queries only
    queries_per_update: 50   # queries added at each update
    update_every_steps: 25000   # env steps between updates (rounded up to whole PPO rollouts)
    max_queries: 1000        # cap on all labelled queries, the initial ones included
    selection: uniform       # uniform | disagreement | entropy: which candidate pairs get labelled
    candidates: 1            # random pairs drawn per pair labelled (1 with uniform, else >= 2)
  tail_fraction: 0.0         # share of queries: an ended episode's tail window against a live one
# The paper's Q3: preference RL from a random policy on R_H alone (Christiano et al. 2017): PPO
# on R^_H, learned online from the teacher label.teacher, for task.<name>.baseline_steps (pi_beta's
# budget); no pi_beta, no R^_beta.
scratch:
  tasks: []                  # tasks with such a run (one per run seed); [] none
  initial_queries: 100       # queries labelled on the random initial policy's episodes
  online:                    # as baseline.online
    enabled: true            # false: the initial queries only
    queries_per_update: 50   # queries added at each update
    update_every_steps: 25000   # env steps between updates
    max_queries: 1400        # cap on all labelled queries, the initial ones included
    selection: uniform       # uniform | disagreement | entropy
    candidates: 1            # pairs drawn per pair labelled
  tail_fraction: 0.0         # as baseline.tail_fraction
reward_model:                # R^_beta and R^_H: ensembles of tanh MLPs on (obs, action, absorbing)
  hidden: [256, 256, 256]    # hidden layer sizes of each member
  ensemble_size: 3           # members; the reward is their mean
  epochs: 30                 # epochs of a fit from scratch
  refit_epochs: 3            # epochs of each warm-started refit on new online queries
  batch_size: 32             # queries per gradient step
  learning_rate: 3.0e-4      # AdamW's learning rate
  weight_decay: 1.0e-5       # AdamW's (decoupled) weight decay
  val_fraction: 0.2          # share of the queries held out to measure validation accuracy
  noise_prob: 0.1            # Christiano et al.: 10% of answers assumed random
  beta_refit_queries: 600    # fit_reward: (re)fit R^_beta on this many queries of the rollouts
  seed: 0                    # seeds initialisation and shuffling (plus the run seed)
  # where a learned reward pays for an ending: absorbing (per step to the time limit) or
  # transition (once, as one segment's worth, on the terminal step; the absorbing steps pay 0)
  ending: absorbing
  bfloat16: false            # true: PPO's relabelling in bfloat16 (faster with AMX; other numbers)
# Episodes of pi_beta to cut queries from: 60 as it is, 60 with action noise 1.0 (they also crash
# and fall), so that the queries show every kind of ending.
rollouts:
  episodes: 60               # episodes per action-noise level
  seed: 1000                 # episode i of level j resets with seed + j * episodes + i
  deterministic: true        # pi_beta's mean action (false: sampled)
  action_noise: [0.0, 1.0]   # std of Gaussian noise on the actions, one set of episodes each
# Segment pairs cut from the rollouts for R^_H (the sweep's online queries and R^_beta's refit
# use end_fraction, tail_fraction, pairing and episode_uniform too).
queries:
  n_queries: 300             # queries cut from pi_beta's rollouts
  rounds: 3                  # they are split into rounds (human.render_rounds picks rounds)
  seed: 0                    # seeds the draw (plus the run seed)
  end_fraction: 0.2          # share of segments that hold an episode's end
  # share of queries that pit an ended episode's final state, held still, against a live window
  # (0.2 raised LunarLander's and Hopper's Omega_H = 1 metric; research: tail-sweep)
  tail_fraction: 0.2
  pairing: same_time         # same_time: a pair's two segments start at the same step | uniform
  episode_uniform: true      # draw each episode equally often (then a window in it)
# Simulated teachers (B-Pref, Lee et al. 2021) on R_H; who labels is per task (label_source).
# beta: P(a) = sigmoid(beta (R(a) - R(b))), null = rational; gamma: myopic weight gamma^(H-1-k);
# mistake: flip share; skip / equal: fractions of the mean segment return (equal null: the
# task's tie_threshold). All label every query.
label:
  seed: 0                    # seeds the teachers' random answers (plus the run seed)
  teacher: oracle            # the teacher that trains R^_H and answers online queries
  teachers:                  # every teacher labels the same queries (the report compares them)
    oracle:     {beta: null, gamma: 1.0, mistake: 0.1, skip: 0.0, equal: null}   # the paper's
    stochastic: {beta: 1.0, gamma: 1.0, mistake: 0.0, skip: 0.0, equal: 0.0}
    myopic:     {beta: null, gamma: 0.9, mistake: 0.0, skip: 0.0, equal: 0.0}
    skip:       {beta: null, gamma: 1.0, mistake: 0.0, skip: 0.1, equal: 0.0}
    equal:      {beta: null, gamma: 1.0, mistake: 0.0, skip: 0.0, equal: 0.1}
    mistake:    {beta: null, gamma: 1.0, mistake: 0.1, skip: 0.0, equal: 0.0}
# Stage sweep: one policy per Omega, bootstrapped from pi_beta.
sweep:
  # online queries on each policy's own episodes, R^_H refitted (keys as baseline.online; the
  # label stage's queries count towards max_queries). Selection disagreement passed 11 checks
  # to uniform's 10 but failed Hopper's check 1, so uniform stays (research: disagreement).
  online:
    enabled: true            # false: R^_H stays as fit_reward fitted it
    queries_per_update: 20   # queries added at each update
    update_every_steps: 20000   # env steps between updates (rounded up to whole PPO rollouts)
    max_queries: 400         # cap on all labelled queries, the label stage's included
    selection: uniform       # uniform | disagreement | entropy
    candidates: 1            # pairs drawn per pair labelled
  standardize: true          # each learned reward to mean 0, std 1 on pi_beta's rollouts first
  critic_warmup_steps: 49152 # value function only, on the new reward, before the actor moves
human:
  aggregate: majority        # majority | mean: several workers' answers -> one label
  render_rounds: [0]         # rounds whose clips and MTurk HIT files are produced
  base_url: "https://example.com/prefpipe-clips"   # where you host the clips for MTurk
  # the task text shown to workers above each pair of clips
  instructions: >-
    Watch both clips. Which robot behaves the way you prefer? Choose left or right; choose
    can't tell if they seem equally good, and not comparable if the two clips show situations
    too different to compare.
  seed: 0                    # the run seed whose queries people label (one of seeds)
evaluate:                    # fixed-seed evaluation episodes of every policy, all recorded (Rerun)
  episodes: 50               # episodes per policy
  seed: 10000                # episode i resets with seed + i
  deterministic: true        # the policy's mean action (false: sampled)
# The learned-reward audit (fit_reward): held-out episodes of a random policy, pi_beta and pi_beta
# with sampled actions, and pairs of their segments on which R^_H is checked against the oracle.
audit:
  episodes: 5                # episodes per policy
  seed: 20000                # episode i of run seed s resets with seed + 1000 * s + i
  pairs: 1000                # segment pairs compared with the error-free oracle (0: none)
# The report's queries-to-L table: queries a sweep curve needs to reach level L.
report:
  queries_level: 0.9         # L: this share of the Omega_H = 1 policy's metric gain over pi_beta
  queries_keep: 0.8          # at L, the curve must also keep this share of pi_beta's env return
  queries_window: 20         # episodes of the rolling means on the sweep's training curves
