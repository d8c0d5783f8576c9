# Fresh-seed Hopper profile (issue 9): Hopper alone at run seeds 5-9, which no Hopper run used
# before, with R_H = R_beta + 20 * R_p (the weight chosen by the label statistic at seeds 0-2,
# research/experiments/hopper-weight-2026-12-21.md; the default since it passed here) and the default
# params otherwise: the out-of-sample test of that weight
# (research/experiments/hopper-fresh-2026-12-22.md). Compose it into a copy's params.yaml and run
# `prefpipe repro --jobs 2`, or `make repro PROFILE=hopper-fresh`.
# Committed results: reports/hopper-fresh/ (its RUN.md says how they were run).
profile: hopper-fresh
tasks: [hopper]
seeds: [5, 6, 7, 8, 9]
human: {seed: 5}
