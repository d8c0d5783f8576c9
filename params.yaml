# Default profile: what `make repro` runs. LunarLander and social navigation; see README for its cost.
# Every key is required (no defaults in prefpipe/config.py). profiles/<name>.yaml hold only the keys
# in which other profiles differ from this file: `make repro PROFILE=<name>` (see README).
profile: default
tasks: [lunar, social_nav, hopper]
seeds: [0]                   # run seeds: each its own pi_beta, queries, labels and reward fits
omegas: [0.0, 0.25, 0.5, 0.75, 1.0]   # Omega_H of each sweep policy; Omega_beta = 1 - Omega_H
task:
  lunar:
    # RL-Zoo's LunarLanderContinuous PPO settings; actor and critic 128-128 (paper Sec. V-A).
    ppo: {n_envs: 16, n_steps: 1024, batch_size: 64, n_epochs: 4, learning_rate: 3.0e-4,
          gamma: 0.999, gae_lambda: 0.98, ent_coef: 0.01, clip_range: 0.2,
          net_arch: [128, 128], normalize_obs: false}
    baseline_steps: 800000
    sweep_steps: 200000
    segment_length: 50       # steps per segment (1 s at the env's 50 fps)
    clip_fps: 20             # clips of 2.5 s for a human (slowed down)
    clip_every: 1            # every step is a frame
    # R_H = R_beta + 4.0 * R_p. Weight 2 let R_p decide 6-10% of the strict labels and R^_H
    # ordered the pairs R_p decides no better than chance (audit: 0.30 at seed 0); weight 4 gave
    # 0.90-0.92 at seeds 0, 1, 3 (research/experiments/reward-audit-2026-12-16.md).
    preference_weight: 4.0
    tie_threshold: 0.5       # |R_H(a) - R_H(b)| below this: (0.5, 0.5)
    noise_hold: 1            # rollouts' action noise: a fresh draw every step
    env_kwargs: {}
    baseline_reward: env     # env | estimated (see baseline below)
    label_source: oracle     # oracle | human (answers in data/human/<task>/)
    filmstrip_every: 40      # the report's filmstrips show every 40th step (0.8 s)
    # true: the sweep's learned rewards pay at most their mean on pi_beta's real steps on the
    # absorbing state (no ending pays more than pi_beta's average live step;
    # research/experiments/absorbing-cap-2026-12-22.md)
    absorbing_cap: false
    sweep_online: {}         # keys of sweep.online this task's sweep sets otherwise
  social_nav:
    # SB3's default PPO settings, 4 envs; actor and critic 128-128 (paper Sec. V-A).
    ppo: {n_envs: 4, n_steps: 2048, batch_size: 64, n_epochs: 10, learning_rate: 3.0e-4,
          gamma: 0.99, gae_lambda: 0.95, ent_coef: 0.0, clip_range: 0.2,
          net_arch: [128, 128], normalize_obs: false}
    baseline_steps: 300000
    # 200k (was 100k; paper: 500k) passed checks 1-5 at seeds 0-2, 100k 2, 3 and 5
    # (research/experiments/social-sweep-steps-2026-12-24.md)
    sweep_steps: 200000
    segment_length: 25       # 2.5 s at dt = 0.1 s
    clip_fps: 10             # real time: clips of 2.5 s
    clip_every: 1
    # R_H = R_beta + 3.0 * sfm_intensity per step: a third of the strict labels are decided by
    # R_p (1.0: 17%, too few to teach the lever; research/experiments/social-nav-2026-12-16.md).
    preference_weight: 3.0
    tie_threshold: 0.1
    noise_hold: 25           # one segment: noise drawn per step averages out over a segment
    env_kwargs: {}
    baseline_reward: env
    label_source: oracle
    filmstrip_every: 20      # 2 s
    absorbing_cap: false
    sweep_online: {}         # keys of sweep.online this task's sweep sets otherwise
  hopper:
    # 16 envs, 256 steps each, VecNormalize on observations, 128-128 as the paper. Batch 128 and
    # 10 epochs (320 gradient steps per 4,096 env steps; batch 512 x 5 epochs gave 40): pi_beta's
    # env return 3,700 / 1,258 / 3,316 at seeds 0-2 instead of 884 / 609 / 2,169, at 1.65x the
    # training time (research/experiments/hopper-ppo-2026-12-24.md).
    ppo: {n_envs: 16, n_steps: 256, batch_size: 128, n_epochs: 10, learning_rate: 3.0e-4,
          gamma: 0.99, gae_lambda: 0.95, ent_coef: 0.0, clip_range: 0.2,
          net_arch: [128, 128], normalize_obs: true}
    baseline_steps: 800000
    sweep_steps: 200000
    segment_length: 100      # 0.8 s at the env's 125 Hz: two or three hops
    clip_fps: 50             # clips of 2 s for a human (slowed down)
    clip_every: 4            # 12.5 frames a second: MuJoCo frames cost 80 ms each here (EGL on a CPU)
    # R_H = R_beta + 20.0 * height above 1.25 m (capped at 0.5 m). Weight 5 let R_p decide 5-9%
    # of the strict labels; 20 passed checks 1-4 at fresh seeds 5-9 (reports/hopper-fresh/,
    # research/experiments/hopper-fresh-2026-12-22.md).
    preference_weight: 20.0
    tie_threshold: 1.0
    noise_hold: 1
    env_kwargs: {}
    baseline_reward: env
    label_source: oracle
    filmstrip_every: 50      # 0.4 s
    absorbing_cap: false
    sweep_online: {}         # keys of sweep.online this task's sweep sets otherwise
baseline:
  # task.<name>.baseline_reward: env: plain PPO on the env reward (these keys unused; fit_reward
  # fits R^_beta from a 0%-error oracle for the audit). estimated: PPO on R^_beta learned online
  # (the paper's choice for lunar and hopper; see profiles/paper.yaml).
  initial_queries: 200
  online: {enabled: true, queries_per_update: 50, update_every_steps: 25000, max_queries: 1000,
           selection: uniform, candidates: 1, deterministic_share: 0.0}
  # tail windows (as queries.tail_fraction) in these queries: 0.2 taught LunarLander's R^_beta,
  # from the random policy's wrecks, that a crash beats flying (reports/estimated-tail/)
  tail_fraction: 0.0
# The paper's Q3: preference RL from a random policy on R_H alone (Christiano et al. 2017): PPO
# on R^_H, learned online from the teacher label.teacher, for task.<name>.baseline_steps (pi_beta's
# budget); no pi_beta, no R^_beta. tasks: which tasks get such a run (each run seed); [] none.
scratch:
  tasks: []
  initial_queries: 100
  online: {enabled: true, queries_per_update: 50, update_every_steps: 25000, max_queries: 1400,
           selection: uniform, candidates: 1, deterministic_share: 0.0}
  tail_fraction: 0.0
reward_model:
  hidden: [256, 256, 256]
  ensemble_size: 3
  epochs: 30
  refit_epochs: 3
  batch_size: 32
  learning_rate: 3.0e-4
  weight_decay: 1.0e-5
  val_fraction: 0.2
  noise_prob: 0.1           # Christiano et al.: 10% of answers assumed random
  beta_refit_queries: 600   # fit_reward: (re)fit R^_beta on this many queries of the rollouts
  seed: 0
  # where a learned reward pays for an ending: absorbing (per step to the time limit) or
  # transition (once, as one segment's worth, on the terminal step; the absorbing steps pay 0)
  ending: absorbing
  bfloat16: false           # true: PPO's relabelling in bfloat16 (faster with AMX; other numbers)
# 60 episodes of pi_beta as it is, 60 with action noise 1.0 (they also crash and fall), so the
# queries show every kind of ending (measured on LunarLander: issue 9's runs, README).
rollouts: {episodes: 60, seed: 1000, deterministic: true, action_noise: [0.0, 1.0]}
# 20% of segments hold an episode's end; the two segments of a pair start at the same step of
# their episodes; every episode is drawn equally often (also for online queries). tail_fraction:
# that share of queries pits an ended episode's final state, held still, against a live window
# (R^_H's queries, the sweep's online ones, R^_beta's refit; 0.2 raised LunarLander's and
# Hopper's Omega_H = 1 metric and cut Hopper's falls there: research/experiments/tail-sweep-2026-12-22.md).
queries: {n_queries: 300, rounds: 3, seed: 0, end_fraction: 0.2, tail_fraction: 0.2,
          pairing: same_time, episode_uniform: true}
# Simulated teachers (B-Pref, Lee et al. 2021) on R_H; who labels is per task (label_source).
# beta: P(a) = sigmoid(beta (R(a) - R(b))), null = rational; gamma: myopic weight gamma^(H-1-k);
# mistake: flip share; skip / equal: fractions of the mean segment return (equal null: the
# task's tie_threshold). All label every query; `teacher` trains R^_H and answers online queries.
label:
  seed: 0
  teacher: oracle
  teachers:
    oracle:     {beta: null, gamma: 1.0, mistake: 0.1, skip: 0.0, equal: null}   # the paper's
    stochastic: {beta: 1.0, gamma: 1.0, mistake: 0.0, skip: 0.0, equal: 0.0}
    myopic:     {beta: null, gamma: 0.9, mistake: 0.0, skip: 0.0, equal: 0.0}
    skip:       {beta: null, gamma: 1.0, mistake: 0.0, skip: 0.1, equal: 0.0}
    equal:      {beta: null, gamma: 1.0, mistake: 0.0, skip: 0.0, equal: 0.1}
    mistake:    {beta: null, gamma: 1.0, mistake: 0.1, skip: 0.0, equal: 0.0}
sweep:
  # selection disagreement (candidates 3) at five seeds passed 11 checks against uniform's 10 but
  # failed Hopper's check 1, which uniform passes, so uniform stays (run 11:
  # research/experiments/disagreement-2026-12-16.md).
  online: {enabled: true, queries_per_update: 20, update_every_steps: 20000, max_queries: 400,
           selection: uniform, candidates: 1, deterministic_share: 0.0}
  standardize: true         # each learned reward to mean 0, std 1 on pi_beta's rollouts before Omega
  critic_warmup_steps: 49152 # value function only, on the new reward, before the actor moves
  # k: absorbing steps pay the ensemble's mean - k std. k = 1 mended the three worst LunarLander
  # items of k = 0, but at five seeds it failed more checks on every task than 0 (run 10:
  # research/experiments/pessimism-2026-12-16.md).
  pessimism: 0.0
human:
  aggregate: majority        # majority | mean: several workers' answers -> one label
  render_rounds: [0]         # rounds whose clips and MTurk HIT files are produced
  base_url: "https://example.com/prefpipe-clips"   # where you host the clips for MTurk
  instructions: >-
    Watch both clips. Which robot behaves the way you prefer? Choose left or right; choose
    can't tell if they seem equally good, and not comparable if the two clips show situations
    too different to compare.
  seed: 0                    # the run seed whose queries people label (one of seeds)
evaluate: {episodes: 50, seed: 10000, deterministic: true}   # every episode is recorded (Rerun)
# Held-out episodes per policy for the learned-reward audit, and segment pairs of them on which
# R^_H is compared with the error-free oracle (on all pairs, and on those the preference decides).
audit: {episodes: 5, seed: 20000, pairs: 1000}
# The report's queries-to-L table: L = this share of the Omega_H = 1 policy's metric gain over
# pi_beta, reached while keeping queries_keep of pi_beta's env return, on rolling means of
# queries_window episodes of the sweep's training curves.
report: {queries_level: 0.9, queries_keep: 0.8, queries_window: 20}
