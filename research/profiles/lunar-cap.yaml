# Absorbing-cap profile (issue 9, LunarLander check 3): LunarLander alone at lunar-fresh's run
# seeds 5-9 with task.lunar.absorbing_cap on (the sweep's learned rewards pay at most their mean
# on pi_beta's real steps on the absorbing state) and the default params otherwise. Seeds 5, 6
# and 9 ran first (6 and 9 are the two whose sweep crashed in reports/lunar-fresh/), then 7 and 8.
# The rule, written before the run:
# research/experiments/absorbing-cap-2026-12-22.md. Compose it into a copy's params.yaml and run
# `prefpipe repro --jobs 2`, or `make repro PROFILE=lunar-cap`. Committed results:
# reports/lunar-cap/ (its RUN.md says how they were run).
profile: lunar-cap
tasks: [lunar]
seeds: [5, 6, 7, 8, 9]
task:
  lunar: {absorbing_cap: true}
human: {seed: 5}
