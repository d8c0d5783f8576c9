# Fresh-seed profile (issue 9): LunarLander alone at run seeds 5-9, which no choice of params
# looked at before run batch 12, with the default params otherwise: the out-of-sample test of the
# defaults. Compose it into a copy's params.yaml and run `prefpipe repro --jobs 2` (70.5 min on
# 2 cores, none from cache), or `make repro PROFILE=lunar-fresh`. Committed results:
# reports/lunar-fresh/ (its RUN.md says how they were run). Run batch 12 ran it with
# task.lunar.sweep_online {40, 600} laid over (research/experiments/disagreement-2026-12-16.md).
profile: lunar-fresh
tasks: [lunar]
seeds: [5, 6, 7, 8, 9]
human: {seed: 5}
