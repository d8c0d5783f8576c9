# Reproduction profile (issue 9's acceptance run, issue 10's from-scratch runs): the default
# profile at five run seeds, each its own pi_beta, queries, labels and reward fits; 50 evaluation
# episodes per policy (as in params.yaml); a from-scratch run (stage scratch) per seed on
# LunarLander and Hopper (the committed results have scratch at seeds 0-2 only). Seed 0's items
# are the default profile's own, so DVC's run-cache shares them. Its committed results:
# reports/reproduction/ (README). Run: `make repro PROFILE=reproduction` or compose it into a
# copy's params.yaml and run `prefpipe repro --jobs 2`.
profile: reproduction
seeds: [0, 1, 2, 3, 4]
scratch: {tasks: [lunar, hopper]}
