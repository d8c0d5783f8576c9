# Hopper and social navigation at run seeds 0-2 with the default params (issue 9: the current
# sweep, whose baseline term is the env reward, at several seeds on the two tasks lunar-fresh
# does not cover). Seed 0's items are the default profile's own, so DVC's run-cache shares them.
# Compose it into a copy's params.yaml and run `prefpipe repro --jobs 2`, or
# `make repro PROFILE=seeds-hopper-social`. Committed results: reports/seeds-hopper-social/
# (its RUN.md says how they were run). Hopper's R_p weight is pinned at 5, the default when that
# set ran (the default is 20 since reports/hopper-fresh/).
profile: seeds-hopper-social
tasks: [hopper, social_nav]
seeds: [0, 1, 2]
task:
  hopper: {preference_weight: 5.0}
