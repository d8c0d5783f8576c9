# Fresh-seed profile (issue 9): LunarLander alone at run seeds 5-9, which no earlier choice of
# params looked at, with the sweep's online labels doubled for LunarLander (queries_per_update
# 40, max_queries 600: chosen at seeds 0-4, docs/experiments/disagreement-2026-12-16.md). It
# tests that choice out of sample. Compose it into a copy's params.yaml and run
# `prefpipe repro --jobs 2` (70.5 min on 2 cores), or `make repro PROFILE=lunar-fresh`.
# Committed results: reports/lunar-fresh/ (its RUN.md says how they were run).
profile: lunar-fresh
tasks: [lunar]
seeds: [5, 6, 7, 8, 9]
human: {seed: 5}
task:
  lunar: {sweep_online: {queries_per_update: 40, max_queries: 600}}
