"""The studies of the paper, one module each; each is a thin caller of :mod:`model`.

Every study module has a pure ``compute(p, settings)`` returning tables (pandas), a
``main(config, outputs, config_text=None)`` entry that the Snakefile calls with the config and its
output paths, and a declaration ``STUDY = registry.Study(...)`` of its outputs, config sections,
captions and report section (:mod:`studies.registry`, which finds the studies by scanning this
package).  File output lives in :mod:`studies.output`; the load-step scenario and the logs call
in :mod:`studies.common`; config validation in :mod:`studies.settings`.
"""
