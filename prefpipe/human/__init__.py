"""Human preferences: HIT files for MTurk, the local labelling page, the import of answers and
agreement with the oracle.

- :mod:`prefpipe.human.answers`: the four answer choices, their labels, the answer tables' columns.
- :mod:`prefpipe.human.hits`: clip names, the HIT input CSV and the HIT template.
- :mod:`prefpipe.human.label_server` (with :mod:`prefpipe.human.store`): the local page.
- :mod:`prefpipe.human.mturk` (with :mod:`prefpipe.human.batch`): the import of answer CSVs.
- :mod:`prefpipe.human.agreement`: people vs the oracle, the paper's Z-test.

Nothing is imported here, so a stage that needs one module loads only that module.
"""
