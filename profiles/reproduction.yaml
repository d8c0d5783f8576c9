# Reproduction profile (issue 9's acceptance run): the default profile at five run seeds, each
# its own pi_beta, queries, labels and reward fits; 50 evaluation episodes per policy (as in
# params.yaml). Seed 0's items are the default profile's own, so DVC's run-cache shares them:
# after `make repro`, only seeds 1-4 run. Seeds 3 and 4 were added in run batch 24
# (research/experiments/seeds-3-4-2026-12-24.md). Its committed results: reports/reproduction/
# (its RUN.md: revision, machine, wall time). Run: `make repro PROFILE=reproduction`, or compose
# it into a copy's params.yaml and run `prefpipe repro --jobs 2`; one task at a time
# (`tasks: [<task>]` composed in) keeps each run shorter. The from-scratch runs (stage scratch)
# are not part of it: add `scratch: {tasks: [lunar, hopper]}` for them (12-20 min each on 2 cores).
profile: reproduction
seeds: [0, 1, 2, 3, 4]
