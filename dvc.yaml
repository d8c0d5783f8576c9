# prefpipe pipeline. Every path lives here and reaches a stage as an option.
# One name per item, the one DVC gives it: upstream items are <task>-<seed> (train_baseline@lunar-0),
# sweep and evaluate items <task>-<Omega_H>-<seed> (sweep@lunar-0.25-0); their paths use the same
# name. Each stage runs `python -m stages.cli <command>` (the workspace's own code, never an installed
# copy) and its deps list exactly the code that command imports (tests/test_dvc_deps.py).
stages:
  train_baseline:
    matrix:
      task: ${tasks}
      seed: ${seeds}
    cmd: >-
      python -m stages.cli train-baseline --params params.yaml --task ${item.task} --seed ${item.seed}
      --out data/baseline/${item.task}-${item.seed}
      --curve reports/plots/train_baseline/${item.task}-${item.seed}.tsv
      --metrics reports/metrics/train_baseline/${item.task}-${item.seed}.json
    deps:
      - prefpipe/__init__.py
      - prefpipe/config.py
      - prefpipe/config_sections.py
      - prefpipe/data.py
      - prefpipe/envs
      - prefpipe/human/__init__.py
      - prefpipe/human/answers.py
      - prefpipe/io.py
      - prefpipe/oracle.py
      - prefpipe/pairs.py
      - prefpipe/pipeline/__init__.py
      - prefpipe/pipeline/baseline.py
      - prefpipe/pipeline/curves.py
      - prefpipe/pipeline/items.py
      - prefpipe/pipeline/models.py
      - prefpipe/pipeline/online.py
      - prefpipe/pipeline/oracles.py
      - prefpipe/policy_checks.py
      - prefpipe/policy_io.py
      - prefpipe/registration.py
      - prefpipe/reward_model.py
      - prefpipe/shapes.py
      - prefpipe/tasks
      - prefpipe/teachers.py
      - prefpipe/training.py
      - prefpipe/validation.py
      - prefpipe/wrappers.py
      - stages/__init__.py
      - stages/common.py
      - stages/train_baseline.py
    params:
      - baseline
      - queries.end_fraction  # the online and refit queries' draw (not n_queries, rounds, seed)
      - queries.pairing
      - queries.episode_uniform
      - reward_model
      - task.${item.task}.ppo
      - task.${item.task}.baseline_reward
      - task.${item.task}.baseline_steps
      - task.${item.task}.segment_length
      - task.${item.task}.preference_weight
      - task.${item.task}.env_kwargs
    outs:
      - data/baseline/${item.task}-${item.seed}
      - reports/metrics/train_baseline/${item.task}-${item.seed}.json:
          cache: false
    plots:
      - reports/plots/train_baseline/${item.task}-${item.seed}.tsv:
          cache: false
          title: "pi_beta training: env return per episode"
          x: step
          y: env_return
          x_label: environment steps
          y_label: episode return (env reward)

  sample_rollouts:
    matrix:
      task: ${tasks}
      seed: ${seeds}
    cmd: >-
      python -m stages.cli sample-rollouts --params params.yaml --task ${item.task}
      --baseline data/baseline/${item.task}-${item.seed}
      --out data/rollouts/${item.task}-${item.seed}.npz
      --metrics reports/metrics/sample_rollouts/${item.task}-${item.seed}.json
    deps:
      - prefpipe/__init__.py
      - prefpipe/audit.py
      - prefpipe/config.py
      - prefpipe/config_sections.py
      - prefpipe/data.py
      - prefpipe/envs
      - prefpipe/human/__init__.py
      - prefpipe/human/answers.py
      - prefpipe/io.py
      - prefpipe/oracle.py
      - prefpipe/pairs.py
      - prefpipe/pipeline/__init__.py
      - prefpipe/pipeline/items.py
      - prefpipe/pipeline/rollouts.py
      - prefpipe/policy_checks.py
      - prefpipe/policy_io.py
      - prefpipe/registration.py
      - prefpipe/reward_model.py
      - prefpipe/shapes.py
      - prefpipe/tasks
      - prefpipe/teachers.py
      - prefpipe/training.py
      - prefpipe/validation.py
      - prefpipe/wrappers.py
      - stages/__init__.py
      - stages/common.py
      - stages/sample_rollouts.py
      - data/baseline/${item.task}-${item.seed}
    params:
      - rollouts
      - task.${item.task}.ppo
      - task.${item.task}.preference_weight
      - task.${item.task}.env_kwargs
      - task.${item.task}.noise_hold
    outs:
      - data/rollouts/${item.task}-${item.seed}.npz
      - reports/metrics/sample_rollouts/${item.task}-${item.seed}.json:
          cache: false

  make_queries:
    matrix:
      task: ${tasks}
      seed: ${seeds}
    cmd: >-
      python -m stages.cli make-queries --params params.yaml --task ${item.task} --seed ${item.seed}
      --rollouts data/rollouts/${item.task}-${item.seed}.npz
      --out data/queries/${item.task}-${item.seed}.parquet
      --metrics reports/metrics/make_queries/${item.task}-${item.seed}.json
    deps:
      - prefpipe/__init__.py
      - prefpipe/config.py
      - prefpipe/config_sections.py
      - prefpipe/data.py
      - prefpipe/envs
      - prefpipe/io.py
      - prefpipe/pairs.py
      - prefpipe/pipeline/__init__.py
      - prefpipe/pipeline/items.py
      - prefpipe/pipeline/queries.py
      - prefpipe/registration.py
      - prefpipe/reward_model.py
      - prefpipe/shapes.py
      - prefpipe/tables.py
      - prefpipe/tasks
      - prefpipe/validation.py
      - stages/__init__.py
      - stages/common.py
      - stages/make_queries.py
      - data/rollouts/${item.task}-${item.seed}.npz
    params:
      - queries
      - task.${item.task}.segment_length
    outs:
      - data/queries/${item.task}-${item.seed}.parquet
      - reports/metrics/make_queries/${item.task}-${item.seed}.json:
          cache: false

  # The human study: people label the queries of one seed's rollouts (human.seed).
  render_queries:
    foreach: ${tasks}
    do:
      cmd: >-
        python -m stages.cli render-queries --params params.yaml --task ${item}
        --rollouts data/rollouts/${item}-${human.seed}.npz
        --queries data/queries/${item}-${human.seed}.parquet
        --out data/clips/${item} --metrics reports/metrics/render_queries/${item}.json
      deps:
        - prefpipe/__init__.py
        - prefpipe/clips.py
        - prefpipe/config.py
        - prefpipe/config_sections.py
        - prefpipe/data.py
        - prefpipe/envs
        - prefpipe/human/__init__.py
        - prefpipe/human/answers.py
        - prefpipe/human/hits.py
        - prefpipe/io.py
        - prefpipe/pairs.py
        - prefpipe/pipeline/__init__.py
        - prefpipe/pipeline/items.py
        - prefpipe/pipeline/queries.py
        - prefpipe/pipeline/render.py
        - prefpipe/registration.py
        - prefpipe/reward_model.py
        - prefpipe/shapes.py
        - prefpipe/tables.py
        - prefpipe/tasks
        - prefpipe/validation.py
        - stages/__init__.py
        - stages/common.py
        - stages/render_queries.py
        - data/rollouts/${item}-${human.seed}.npz
        - data/queries/${item}-${human.seed}.parquet
      params:
        - human.render_rounds
        - human.seed
        - rollouts.seed
        - task.${item}.segment_length
        - task.${item}.clip_fps
        - task.${item}.clip_every
        - task.${item}.env_kwargs
      outs:
        - data/clips/${item}
        - reports/metrics/render_queries/${item}.json:
            cache: false

  export_hits:
    foreach: ${tasks}
    do:
      cmd: >-
        python -m stages.cli export-hits --params params.yaml --task ${item}
        --queries data/queries/${item}-${human.seed}.parquet --out data/hits/${item}
        --metrics reports/metrics/export_hits/${item}.json
      deps:
        - prefpipe/__init__.py
        - prefpipe/config.py
        - prefpipe/config_sections.py
        - prefpipe/data.py
        - prefpipe/envs
        - prefpipe/human/__init__.py
        - prefpipe/human/answers.py
        - prefpipe/human/hits.py
        - prefpipe/human/published.py
        - prefpipe/human/store.py
        - prefpipe/io.py
        - prefpipe/pairs.py
        - prefpipe/pipeline/__init__.py
        - prefpipe/pipeline/hits.py
        - prefpipe/pipeline/items.py
        - prefpipe/pipeline/queries.py
        - prefpipe/registration.py
        - prefpipe/reward_model.py
        - prefpipe/shapes.py
        - prefpipe/tables.py
        - prefpipe/tasks
        - prefpipe/validation.py
        - stages/__init__.py
        - stages/common.py
        - stages/export_hits.py
        - prefpipe/human/templates/hit.html
        - data/queries/${item}-${human.seed}.parquet
      params:
        - human.render_rounds
        - human.seed
        - human.base_url
        - human.instructions
      outs:
        - data/hits/${item}
        - reports/metrics/export_hits/${item}.json:
            cache: false

  label:
    matrix:
      task: ${tasks}
      seed: ${seeds}
    cmd: >-
      python -m stages.cli label make --params params.yaml --task ${item.task} --seed ${item.seed}
      --rollouts data/rollouts/${item.task}-${item.seed}.npz
      --queries data/queries/${item.task}-${item.seed}.parquet
      --human data/human/${item.task} --hits data/hits/${item.task}
      --out data/labels/${item.task}-${item.seed}
      --labels-file labels.parquet
      --metrics reports/metrics/label/${item.task}-${item.seed}.json
    deps:
      - prefpipe/__init__.py
      - prefpipe/config.py
      - prefpipe/config_sections.py
      - prefpipe/data.py
      - prefpipe/envs
      - prefpipe/human/__init__.py
      - prefpipe/human/answers.py
      - prefpipe/human/assignments.py
      - prefpipe/human/batch.py
      - prefpipe/human/hits.py
      - prefpipe/human/mturk.py
      - prefpipe/human/published.py
      - prefpipe/human/store.py
      - prefpipe/io.py
      - prefpipe/keep.py
      - prefpipe/oracle.py
      - prefpipe/pairs.py
      - prefpipe/pipeline/__init__.py
      - prefpipe/pipeline/items.py
      - prefpipe/pipeline/labels.py
      - prefpipe/pipeline/oracles.py
      - prefpipe/pipeline/queries.py
      - prefpipe/registration.py
      - prefpipe/reward_model.py
      - prefpipe/shapes.py
      - prefpipe/tables.py
      - prefpipe/tasks
      - prefpipe/teachers.py
      - prefpipe/validation.py
      - stages/__init__.py
      - stages/common.py
      - stages/label.py
      - data/rollouts/${item.task}-${item.seed}.npz
      - data/queries/${item.task}-${item.seed}.parquet
      - data/human/${item.task}
      - data/hits/${item.task}
    params:
      - label
      - human.aggregate
      - human.seed
      - task.${item.task}.label_source
      - task.${item.task}.preference_weight
      - task.${item.task}.tie_threshold
      - task.${item.task}.segment_length
    outs:
      - data/labels/${item.task}-${item.seed}
      - reports/metrics/label/${item.task}-${item.seed}.json:
          cache: false

  ztest:
    foreach: ${tasks}
    do:
      cmd: >-
        python -m stages.cli ztest --params params.yaml --task ${item}
        --labels data/labels/${item}-${human.seed}
        --metrics reports/metrics/ztest/${item}.json
      deps:
        - prefpipe/__init__.py
        - prefpipe/config.py
        - prefpipe/config_sections.py
        - prefpipe/data.py
        - prefpipe/envs
        - prefpipe/human/__init__.py
        - prefpipe/human/agreement.py
        - prefpipe/human/answers.py
        - prefpipe/io.py
        - prefpipe/pipeline/__init__.py
        - prefpipe/pipeline/ztest.py
        - prefpipe/registration.py
        - prefpipe/shapes.py
        - prefpipe/tables.py
        - prefpipe/tasks
        - prefpipe/validation.py
        - stages/__init__.py
        - stages/common.py
        - stages/ztest.py
        - data/labels/${item}-${human.seed}
      params:
        - label
        - human.seed
      outs:
        - reports/metrics/ztest/${item}.json:
            cache: false

  fit_reward:
    matrix:
      task: ${tasks}
      seed: ${seeds}
    cmd: >-
      python -m stages.cli fit-reward --params params.yaml --task ${item.task} --seed ${item.seed}
      --rollouts data/rollouts/${item.task}-${item.seed}.npz
      --queries data/queries/${item.task}-${item.seed}.parquet
      --labels data/labels/${item.task}-${item.seed}/labels.parquet
      --baseline data/baseline/${item.task}-${item.seed}
      --out data/reward/${item.task}-${item.seed}.pt
      --out-beta data/reward_beta/${item.task}-${item.seed}.pt
      --metrics reports/metrics/fit_reward/${item.task}-${item.seed}.json
    deps:
      - prefpipe/__init__.py
      - prefpipe/audit.py
      - prefpipe/config.py
      - prefpipe/config_sections.py
      - prefpipe/data.py
      - prefpipe/envs
      - prefpipe/human/__init__.py
      - prefpipe/human/answers.py
      - prefpipe/io.py
      - prefpipe/keep.py
      - prefpipe/oracle.py
      - prefpipe/pairs.py
      - prefpipe/pipeline/__init__.py
      - prefpipe/pipeline/items.py
      - prefpipe/pipeline/models.py
      - prefpipe/pipeline/oracles.py
      - prefpipe/pipeline/queries.py
      - prefpipe/pipeline/reward.py
      - prefpipe/pipeline/rollouts.py
      - prefpipe/policy_checks.py
      - prefpipe/policy_io.py
      - prefpipe/registration.py
      - prefpipe/reward_model.py
      - prefpipe/shapes.py
      - prefpipe/tables.py
      - prefpipe/tasks
      - prefpipe/teachers.py
      - prefpipe/training.py
      - prefpipe/validation.py
      - prefpipe/wrappers.py
      - stages/__init__.py
      - stages/common.py
      - stages/fit_reward.py
      - data/baseline/${item.task}-${item.seed}
      - data/rollouts/${item.task}-${item.seed}.npz
      - data/queries/${item.task}-${item.seed}.parquet
      - data/labels/${item.task}-${item.seed}
    params:
      - reward_model
      - queries.end_fraction  # the online and refit queries' draw (not n_queries, rounds, seed)
      - queries.tail_fraction
      - queries.pairing
      - queries.episode_uniform
      - audit
      - task.${item.task}.ppo
      - task.${item.task}.baseline_reward
      - task.${item.task}.segment_length
      - task.${item.task}.preference_weight
      - task.${item.task}.env_kwargs
    outs:
      - data/reward/${item.task}-${item.seed}.pt
      - data/reward_beta/${item.task}-${item.seed}.pt
      - reports/metrics/fit_reward/${item.task}-${item.seed}.json:
          cache: false

  sweep:
    matrix:
      task: ${tasks}
      omega: ${omegas}
      seed: ${seeds}
    cmd: >-
      python -m stages.cli sweep --params params.yaml --task ${item.task}
      --omega-human ${item.omega} --seed ${item.seed}
      --baseline data/baseline/${item.task}-${item.seed}
      --reward data/reward/${item.task}-${item.seed}.pt
      --reward-beta data/reward_beta/${item.task}-${item.seed}.pt
      --rollouts data/rollouts/${item.task}-${item.seed}.npz
      --queries data/queries/${item.task}-${item.seed}.parquet
      --labels data/labels/${item.task}-${item.seed}/labels.parquet
      --out data/sweep/${item.task}-${item.omega}-${item.seed}
      --curve reports/plots/sweep/${item.task}-${item.omega}-${item.seed}.tsv
      --metrics reports/metrics/sweep/${item.task}-${item.omega}-${item.seed}.json
    deps:
      - prefpipe/__init__.py
      - prefpipe/config.py
      - prefpipe/config_sections.py
      - prefpipe/data.py
      - prefpipe/envs
      - prefpipe/human/__init__.py
      - prefpipe/human/answers.py
      - prefpipe/io.py
      - prefpipe/keep.py
      - prefpipe/oracle.py
      - prefpipe/pairs.py
      - prefpipe/pipeline/__init__.py
      - prefpipe/pipeline/curves.py
      - prefpipe/pipeline/items.py
      - prefpipe/pipeline/models.py
      - prefpipe/pipeline/oracles.py
      - prefpipe/pipeline/queries.py
      - prefpipe/pipeline/sweep.py
      - prefpipe/policy_checks.py
      - prefpipe/policy_io.py
      - prefpipe/registration.py
      - prefpipe/reward_model.py
      - prefpipe/shapes.py
      - prefpipe/tables.py
      - prefpipe/tasks
      - prefpipe/teachers.py
      - prefpipe/training.py
      - prefpipe/validation.py
      - prefpipe/wrappers.py
      - stages/__init__.py
      - stages/common.py
      - stages/sweep.py
      - data/baseline/${item.task}-${item.seed}
      - data/reward/${item.task}-${item.seed}.pt
      - data/reward_beta/${item.task}-${item.seed}.pt
      - data/rollouts/${item.task}-${item.seed}.npz
      - data/queries/${item.task}-${item.seed}.parquet
      - data/labels/${item.task}-${item.seed}
    params:
      - sweep
      - label
      - queries.end_fraction  # the online and refit queries' draw (not n_queries, rounds, seed)
      - queries.tail_fraction
      - queries.pairing
      - queries.episode_uniform
      - reward_model
      - task.${item.task}.ppo
      - task.${item.task}.baseline_reward   # env: R_beta itself is the baseline term
      - task.${item.task}.label_source
      - task.${item.task}.sweep_steps
      - task.${item.task}.segment_length
      - task.${item.task}.preference_weight
      - task.${item.task}.tie_threshold
      - task.${item.task}.env_kwargs
    outs:
      - data/sweep/${item.task}-${item.omega}-${item.seed}
      - reports/metrics/sweep/${item.task}-${item.omega}-${item.seed}.json:
          cache: false
    plots:
      - reports/plots/sweep/${item.task}-${item.omega}-${item.seed}.tsv:
          cache: false
          title: "Omega policy training: env return per episode"
          x: step
          y: env_return
          x_label: environment steps
          y_label: episode return (env reward)

  # pi_beta itself, evaluated exactly like the Omega policies: Table I's baseline column.
  evaluate_baseline:
    matrix:
      task: ${tasks}
      seed: ${seeds}
    cmd: >-
      python -m stages.cli evaluate --params params.yaml --task ${item.task} --seed ${item.seed}
      --policy data/baseline/${item.task}-${item.seed}
      --reward data/reward/${item.task}-${item.seed}.pt
      --reward-beta data/reward_beta/${item.task}-${item.seed}.pt
      --metrics reports/metrics/evaluate_baseline/${item.task}-${item.seed}.json
      --recording reports/recordings/baseline/${item.task}-${item.seed}.rrd
      --filmstrip reports/media/evaluate_baseline/${item.task}-${item.seed}.png
      --clip reports/media/evaluate_baseline/${item.task}-${item.seed}.mp4
    deps:
      - prefpipe/__init__.py
      - prefpipe/audit.py
      - prefpipe/clips.py
      - prefpipe/config.py
      - prefpipe/config_sections.py
      - prefpipe/data.py
      - prefpipe/envs
      - prefpipe/filmstrip.py
      - prefpipe/human/__init__.py
      - prefpipe/human/answers.py
      - prefpipe/human/hits.py
      - prefpipe/io.py
      - prefpipe/keep.py
      - prefpipe/oracle.py
      - prefpipe/pairs.py
      - prefpipe/pipeline/__init__.py
      - prefpipe/pipeline/evaluate.py
      - prefpipe/pipeline/items.py
      - prefpipe/pipeline/models.py
      - prefpipe/pipeline/rollouts.py
      - prefpipe/policy_checks.py
      - prefpipe/policy_io.py
      - prefpipe/recording.py
      - prefpipe/registration.py
      - prefpipe/reward_model.py
      - prefpipe/shapes.py
      - prefpipe/tasks
      - prefpipe/teachers.py
      - prefpipe/training.py
      - prefpipe/validation.py
      - prefpipe/wrappers.py
      - stages/__init__.py
      - stages/common.py
      - stages/evaluate.py
      - data/baseline/${item.task}-${item.seed}
      - data/reward/${item.task}-${item.seed}.pt
      - data/reward_beta/${item.task}-${item.seed}.pt
    params:
      - evaluate
      - task.${item.task}.ppo
      - task.${item.task}.preference_weight
      - task.${item.task}.env_kwargs
      - task.${item.task}.filmstrip_every
    outs:
      - reports/recordings/baseline/${item.task}-${item.seed}.rrd
      - reports/media/evaluate_baseline/${item.task}-${item.seed}.png
      - reports/media/evaluate_baseline/${item.task}-${item.seed}.mp4
      - reports/metrics/evaluate_baseline/${item.task}-${item.seed}.json:
          cache: false

  evaluate:
    matrix:
      task: ${tasks}
      omega: ${omegas}
      seed: ${seeds}
    cmd: >-
      python -m stages.cli evaluate --params params.yaml --task ${item.task}
      --omega-human ${item.omega} --seed ${item.seed}
      --policy data/sweep/${item.task}-${item.omega}-${item.seed}
      --reward data/reward/${item.task}-${item.seed}.pt
      --reward-beta data/reward_beta/${item.task}-${item.seed}.pt
      --metrics reports/metrics/evaluate/${item.task}-${item.omega}-${item.seed}.json
      --recording reports/recordings/${item.task}-${item.omega}-${item.seed}.rrd
      --filmstrip reports/media/evaluate/${item.task}-${item.omega}-${item.seed}.png
      --clip reports/media/evaluate/${item.task}-${item.omega}-${item.seed}.mp4
    deps:
      - prefpipe/__init__.py
      - prefpipe/audit.py
      - prefpipe/clips.py
      - prefpipe/config.py
      - prefpipe/config_sections.py
      - prefpipe/data.py
      - prefpipe/envs
      - prefpipe/filmstrip.py
      - prefpipe/human/__init__.py
      - prefpipe/human/answers.py
      - prefpipe/human/hits.py
      - prefpipe/io.py
      - prefpipe/keep.py
      - prefpipe/oracle.py
      - prefpipe/pairs.py
      - prefpipe/pipeline/__init__.py
      - prefpipe/pipeline/evaluate.py
      - prefpipe/pipeline/items.py
      - prefpipe/pipeline/models.py
      - prefpipe/pipeline/rollouts.py
      - prefpipe/policy_checks.py
      - prefpipe/policy_io.py
      - prefpipe/recording.py
      - prefpipe/registration.py
      - prefpipe/reward_model.py
      - prefpipe/shapes.py
      - prefpipe/tasks
      - prefpipe/teachers.py
      - prefpipe/training.py
      - prefpipe/validation.py
      - prefpipe/wrappers.py
      - stages/__init__.py
      - stages/common.py
      - stages/evaluate.py
      - data/sweep/${item.task}-${item.omega}-${item.seed}
      - data/reward/${item.task}-${item.seed}.pt
      - data/reward_beta/${item.task}-${item.seed}.pt
      - data/reward_beta/${item.task}-${item.seed}.pt
    params:
      - evaluate
      - task.${item.task}.ppo
      - task.${item.task}.preference_weight
      - task.${item.task}.env_kwargs
      - task.${item.task}.filmstrip_every
    outs:
      - reports/recordings/${item.task}-${item.omega}-${item.seed}.rrd
      - reports/media/evaluate/${item.task}-${item.omega}-${item.seed}.png
      - reports/media/evaluate/${item.task}-${item.omega}-${item.seed}.mp4
      - reports/metrics/evaluate/${item.task}-${item.omega}-${item.seed}.json:
          cache: false

  # The paper's Q3: preference RL from a random policy on R_H alone (no pi_beta, no R^_beta),
  # for the tasks of scratch.tasks ([] in the default profile: no items).
  scratch:
    matrix:
      task: ${scratch.tasks}
      seed: ${seeds}
    cmd: >-
      python -m stages.cli scratch --params params.yaml --task ${item.task} --seed ${item.seed}
      --out data/scratch/${item.task}-${item.seed}
      --curve reports/plots/scratch/${item.task}-${item.seed}.tsv
      --metrics reports/metrics/scratch/${item.task}-${item.seed}.json
    deps:
      - prefpipe/__init__.py
      - prefpipe/config.py
      - prefpipe/config_sections.py
      - prefpipe/data.py
      - prefpipe/envs
      - prefpipe/human/__init__.py
      - prefpipe/human/answers.py
      - prefpipe/io.py
      - prefpipe/oracle.py
      - prefpipe/pairs.py
      - prefpipe/pipeline/__init__.py
      - prefpipe/pipeline/curves.py
      - prefpipe/pipeline/items.py
      - prefpipe/pipeline/models.py
      - prefpipe/pipeline/online.py
      - prefpipe/pipeline/oracles.py
      - prefpipe/pipeline/scratch.py
      - prefpipe/policy_checks.py
      - prefpipe/policy_io.py
      - prefpipe/registration.py
      - prefpipe/reward_model.py
      - prefpipe/shapes.py
      - prefpipe/tasks
      - prefpipe/teachers.py
      - prefpipe/training.py
      - prefpipe/validation.py
      - prefpipe/wrappers.py
      - stages/__init__.py
      - stages/common.py
      - stages/scratch.py
    params:
      - scratch
      - reward_model
      - queries.end_fraction  # the online and refit queries' draw (not n_queries, rounds, seed)
      - queries.pairing
      - queries.episode_uniform
      - label
      - task.${item.task}.ppo
      - task.${item.task}.baseline_steps
      - task.${item.task}.segment_length
      - task.${item.task}.preference_weight
      - task.${item.task}.tie_threshold
      - task.${item.task}.env_kwargs
    outs:
      - data/scratch/${item.task}-${item.seed}
      - reports/metrics/scratch/${item.task}-${item.seed}.json:
          cache: false
    plots:
      - reports/plots/scratch/${item.task}-${item.seed}.tsv:
          cache: false
          title: "From scratch (Q3): task metric per episode"
          x: step
          y: metric
          x_label: environment steps
          y_label: task metric

  report:
    cmd: >-
      python -m stages.cli report --params params.yaml --out reports/index.html
      --metrics reports/metrics/report.json --checks reports/metrics/checks.json
      --summary-pattern "reports/metrics/summary/{task}.json"
      --front-pattern "reports/front/{task}.tsv"
      --queries reports/metrics/queries.json
      --metrics-pattern "reports/metrics/{stage}/{item}.json"
      --curve-pattern "reports/plots/{stage}/{item}.tsv"
      --filmstrip-pattern "reports/media/{stage}/{item}.png"
      --clip-pattern "reports/media/{stage}/{item}.mp4"
      --recording-pattern "reports/recordings/{item}.rrd"
      --baseline-recording-pattern "reports/recordings/baseline/{item}.rrd"
    deps:
      - prefpipe/__init__.py
      - prefpipe/checks.py
      - prefpipe/config.py
      - prefpipe/config_sections.py
      - prefpipe/data.py
      - prefpipe/envs
      - prefpipe/io.py
      - prefpipe/pipeline/__init__.py
      - prefpipe/pipeline/items.py
      - prefpipe/recording.py
      - prefpipe/registration.py
      - prefpipe/report
      - prefpipe/shapes.py
      - prefpipe/tasks
      - prefpipe/validation.py
      - stages/__init__.py
      - stages/common.py
      - stages/report.py
      - prefpipe/templates
      - reports/metrics/train_baseline
      - reports/metrics/sample_rollouts
      - reports/metrics/make_queries
      - reports/metrics/render_queries
      - reports/metrics/export_hits
      - reports/metrics/label
      - reports/metrics/ztest
      - reports/metrics/fit_reward
      - reports/metrics/sweep
      - reports/metrics/evaluate_baseline
      - reports/metrics/evaluate
      - reports/plots
      - reports/media
      - reports/recordings  # the path images' scenes
    params:
      - profile
      - tasks
      - omegas
      - seeds
      - task
      - human.seed
      - report
      - sweep.online.selection    # the queries table names the online selection
      - scratch.online.selection
    outs:
      - reports/index.html:
          cache: false
      - reports/metrics/checks.json:
          cache: false
      - reports/metrics/report.json:
          cache: false
      - reports/metrics/queries.json:
          cache: false
    metrics:
      # What `dvc metrics show` / `dvc metrics diff` / `dvc exp show` list: a few numbers a task.
      - reports/metrics/summary:
          cache: false
    plots:
      # The trade-off front per task: each policy at its mean over seeds (`dvc plots diff`
      # compares runs and profiles); the intervals are the _low / _high columns.
      - reports/front:
          cache: false
          template: scatter
          title: "Trade-off front: baseline objective against the preference metric"
          x: baseline
          y: metric
          x_label: baseline objective (env return; social_nav success %)
          y_label: preference metric (Table I)
