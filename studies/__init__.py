"""The studies of the paper, one module each; each is a thin caller of :mod:`model`.

Every study module has a pure ``compute(...)`` returning tables (pandas) and a ``main(...)``
entry that the Snakefile calls with the config and output paths.  Shared plumbing
(config loading, atomic writes, the load-step scenario) lives in :mod:`studies.common`.
"""
