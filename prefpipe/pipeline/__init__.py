"""What each DVC stage computes, one module per stage (or per concern shared by a few stages).

The stage files in ``stages/`` only parse options, call one function here and time it. Each
dvc.yaml stage lists exactly the modules its command imports (tests/test_dvc_deps.py checks
it), so editing one stage's module re-runs that stage and what follows it, nothing else. Keep
this file free of imports: importing any submodule runs it.
"""
