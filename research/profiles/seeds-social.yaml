# Social navigation at run seeds 0-4 with the default params (issue 9: check 1 at n = 5).
# Seeds 0-2 are the default params' own items of profiles/seeds-hopper-social.yaml, so DVC's
# run-cache shares them. Compose it into a copy's params.yaml and run `prefpipe repro --jobs 2`,
# or `make repro PROFILE=seeds-social` (research/experiments/hopper-fresh-2026-12-22.md).
profile: seeds-social
tasks: [social_nav]
seeds: [0, 1, 2, 3, 4]
