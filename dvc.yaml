# prefpipe pipeline. Every path lives here and reaches a stage as an option.
# Matrix items are named <task>/wH<Omega_H>_s<seed> in artifact paths (prefpipe.report.item_name).
stages:
  train_baseline:
    foreach: ${tasks}
    do:
      cmd: >-
        prefpipe train-baseline --params params.yaml --task ${item}
        --out data/baseline/${item} --curve reports/plots/train_baseline/${item}.tsv
        --metrics reports/metrics/train_baseline/${item}.json
      deps:
        - stages/train_baseline.py
        - prefpipe/pipeline.py
        - prefpipe/config.py
        - prefpipe/data.py
        - prefpipe/io.py
        - prefpipe/training.py
        - prefpipe/wrappers.py
        - prefpipe/reward_model.py
        - prefpipe/oracle.py
        - prefpipe/tasks
        - prefpipe/envs
      params:
        - baseline
        - reward_model
        - task.${item}.ppo
        - task.${item}.baseline_steps
        - task.${item}.segment_length
        - task.${item}.preference_weight
        - task.${item}.env_kwargs
      outs:
        - data/baseline/${item}
      metrics:
        - reports/metrics/train_baseline/${item}.json:
            cache: false
      plots:
        - reports/plots/train_baseline/${item}.tsv:
            cache: false
            x: step
            y: env_return

  sample_rollouts:
    foreach: ${tasks}
    do:
      cmd: >-
        prefpipe sample-rollouts --params params.yaml --task ${item}
        --baseline data/baseline/${item} --out data/rollouts/${item}.npz
        --metrics reports/metrics/sample_rollouts/${item}.json
      deps:
        - stages/sample_rollouts.py
        - prefpipe/pipeline.py
        - prefpipe/config.py
        - prefpipe/data.py
        - prefpipe/io.py
        - prefpipe/training.py
        - prefpipe/wrappers.py
        - prefpipe/tasks
        - prefpipe/envs
        - data/baseline/${item}
      params:
        - rollouts
        - task.${item}.ppo
        - task.${item}.preference_weight
        - task.${item}.env_kwargs
      outs:
        - data/rollouts/${item}.npz
      metrics:
        - reports/metrics/sample_rollouts/${item}.json:
            cache: false

  make_queries:
    foreach: ${tasks}
    do:
      cmd: >-
        prefpipe make-queries --params params.yaml --task ${item}
        --rollouts data/rollouts/${item}.npz --out data/queries/${item}.parquet
        --metrics reports/metrics/make_queries/${item}.json
      deps:
        - stages/make_queries.py
        - prefpipe/pipeline.py
        - prefpipe/config.py
        - prefpipe/data.py
        - prefpipe/io.py
        - data/rollouts/${item}.npz
      params:
        - queries
        - task.${item}.segment_length
      outs:
        - data/queries/${item}.parquet
      metrics:
        - reports/metrics/make_queries/${item}.json:
            cache: false

  render_queries:
    foreach: ${tasks}
    do:
      cmd: >-
        prefpipe render-queries --params params.yaml --task ${item}
        --rollouts data/rollouts/${item}.npz --queries data/queries/${item}.parquet
        --out data/clips/${item} --metrics reports/metrics/render_queries/${item}.json
      deps:
        - stages/render_queries.py
        - prefpipe/pipeline.py
        - prefpipe/config.py
        - prefpipe/data.py
        - prefpipe/io.py
        - prefpipe/clips.py
        - prefpipe/hits.py
        - prefpipe/tasks
        - prefpipe/envs
        - data/rollouts/${item}.npz
        - data/queries/${item}.parquet
      params:
        - human.render_rounds
        - rollouts.seed
        - task.${item}.segment_length
        - task.${item}.clip_fps
        - task.${item}.env_kwargs
      outs:
        - data/clips/${item}
      metrics:
        - reports/metrics/render_queries/${item}.json:
            cache: false

  export_hits:
    foreach: ${tasks}
    do:
      cmd: >-
        prefpipe export-hits --params params.yaml --task ${item}
        --queries data/queries/${item}.parquet --out data/hits/${item}
        --metrics reports/metrics/export_hits/${item}.json
      deps:
        - stages/render_queries.py
        - prefpipe/pipeline.py
        - prefpipe/config.py
        - prefpipe/io.py
        - prefpipe/hits.py
        - data/queries/${item}.parquet
      params:
        - human.render_rounds
        - human.base_url
        - human.instructions
      outs:
        - data/hits/${item}
      metrics:
        - reports/metrics/export_hits/${item}.json:
            cache: false

  label:
    foreach: ${tasks}
    do:
      cmd: >-
        prefpipe label make --params params.yaml --task ${item}
        --rollouts data/rollouts/${item}.npz --queries data/queries/${item}.parquet
        --human data/human/${item} --out data/labels/${item}
        --metrics reports/metrics/label/${item}.json
      deps:
        - stages/label.py
        - prefpipe/pipeline.py
        - prefpipe/config.py
        - prefpipe/data.py
        - prefpipe/io.py
        - prefpipe/oracle.py
        - prefpipe/mturk.py
        - prefpipe/tasks
        - data/rollouts/${item}.npz
        - data/queries/${item}.parquet
        - data/human/${item}
      params:
        - label
        - human.aggregate
        - task.${item}.preference_weight
        - task.${item}.tie_threshold
        - task.${item}.segment_length
      outs:
        - data/labels/${item}
      metrics:
        - reports/metrics/label/${item}.json:
            cache: false

  ztest:
    foreach: ${tasks}
    do:
      cmd: >-
        prefpipe ztest --params params.yaml --task ${item} --labels data/labels/${item}
        --metrics reports/metrics/ztest/${item}.json
      deps:
        - stages/ztest.py
        - prefpipe/pipeline.py
        - prefpipe/config.py
        - prefpipe/data.py
        - prefpipe/agreement.py
        - data/labels/${item}
      params:
        - label.error_rate
      metrics:
        - reports/metrics/ztest/${item}.json:
            cache: false

  fit_reward:
    foreach: ${tasks}
    do:
      cmd: >-
        prefpipe fit-reward --params params.yaml --task ${item}
        --rollouts data/rollouts/${item}.npz --queries data/queries/${item}.parquet
        --labels data/labels/${item}/labels.parquet --out data/reward/${item}/reward_human.pt
        --metrics reports/metrics/fit_reward/${item}.json
      deps:
        - stages/fit_reward.py
        - prefpipe/pipeline.py
        - prefpipe/config.py
        - prefpipe/data.py
        - prefpipe/io.py
        - prefpipe/reward_model.py
        - prefpipe/wrappers.py
        - data/rollouts/${item}.npz
        - data/queries/${item}.parquet
        - data/labels/${item}
      params:
        - reward_model
        - task.${item}.segment_length
      outs:
        - data/reward/${item}/reward_human.pt
      metrics:
        - reports/metrics/fit_reward/${item}.json:
            cache: false

  sweep:
    matrix:
      task: ${tasks}
      omega: ${omegas}
      seed: ${seeds}
    cmd: >-
      prefpipe sweep --params params.yaml --task ${item.task}
      --omega-beta ${item.omega.beta} --omega-human ${item.omega.human} --seed ${item.seed}
      --baseline data/baseline/${item.task} --reward data/reward/${item.task}/reward_human.pt
      --rollouts data/rollouts/${item.task}.npz --queries data/queries/${item.task}.parquet
      --labels data/labels/${item.task}/labels.parquet
      --out data/sweep/${item.task}/wH${item.omega.human}_s${item.seed}
      --curve reports/plots/sweep/${item.task}/wH${item.omega.human}_s${item.seed}.tsv
      --metrics reports/metrics/sweep/${item.task}/wH${item.omega.human}_s${item.seed}.json
    deps:
      - stages/sweep.py
      - prefpipe/pipeline.py
      - prefpipe/config.py
      - prefpipe/data.py
      - prefpipe/io.py
      - prefpipe/training.py
      - prefpipe/wrappers.py
      - prefpipe/reward_model.py
      - prefpipe/oracle.py
      - prefpipe/tasks
      - prefpipe/envs
      - data/baseline/${item.task}
      - data/reward/${item.task}/reward_human.pt
      - data/rollouts/${item.task}.npz
      - data/queries/${item.task}.parquet
      - data/labels/${item.task}
    params:
      - sweep
      - label
      - reward_model
      - task.${item.task}.ppo
      - task.${item.task}.sweep_steps
      - task.${item.task}.segment_length
      - task.${item.task}.preference_weight
      - task.${item.task}.tie_threshold
      - task.${item.task}.env_kwargs
    outs:
      - data/sweep/${item.task}/wH${item.omega.human}_s${item.seed}
    metrics:
      - reports/metrics/sweep/${item.task}/wH${item.omega.human}_s${item.seed}.json:
          cache: false
    plots:
      - reports/plots/sweep/${item.task}/wH${item.omega.human}_s${item.seed}.tsv:
          cache: false
          x: step
          y: env_return

  evaluate:
    matrix:
      task: ${tasks}
      omega: ${omegas}
      seed: ${seeds}
    cmd: >-
      prefpipe evaluate --params params.yaml --task ${item.task}
      --omega-beta ${item.omega.beta} --omega-human ${item.omega.human} --seed ${item.seed}
      --policy data/sweep/${item.task}/wH${item.omega.human}_s${item.seed}
      --baseline data/baseline/${item.task} --reward data/reward/${item.task}/reward_human.pt
      --metrics reports/metrics/evaluate/${item.task}/wH${item.omega.human}_s${item.seed}.json
      --recording reports/recordings/${item.task}/wH${item.omega.human}_s${item.seed}.rrd
    deps:
      - stages/evaluate.py
      - prefpipe/pipeline.py
      - prefpipe/config.py
      - prefpipe/data.py
      - prefpipe/io.py
      - prefpipe/training.py
      - prefpipe/wrappers.py
      - prefpipe/reward_model.py
      - prefpipe/recording.py
      - prefpipe/tasks
      - prefpipe/envs
      - data/sweep/${item.task}/wH${item.omega.human}_s${item.seed}
      - data/baseline/${item.task}
      - data/reward/${item.task}/reward_human.pt
    params:
      - evaluate
      - task.${item.task}.ppo
      - task.${item.task}.preference_weight
      - task.${item.task}.env_kwargs
    outs:
      - reports/recordings/${item.task}/wH${item.omega.human}_s${item.seed}.rrd
    metrics:
      - reports/metrics/evaluate/${item.task}/wH${item.omega.human}_s${item.seed}.json:
          cache: false

  report:
    cmd: >-
      prefpipe report --params params.yaml --out reports/index.html
      --metrics reports/metrics/report.json
      --metrics-pattern "reports/metrics/{stage}/{item}.json"
      --curve-pattern "reports/plots/{stage}/{item}.tsv"
    deps:
      - stages/report.py
      - prefpipe/report.py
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
      - reports/metrics/evaluate
      - reports/plots
    params:
      - profile
      - tasks
      - omegas
      - seeds
      - label
      - baseline.reward
    outs:
      - reports/index.html:
          cache: false
    metrics:
      - reports/metrics/report.json:
          cache: false
