"""The studies of the paper, one module each; each is a thin caller of :mod:`model`.

Every study module has a pure ``compute(p, settings)`` returning tables (pandas), a
``main(config, outputs, config_text=None)`` entry that the Snakefile calls with the config and its
output paths, and a declaration ``STUDY = registry.Study(...)`` of its outputs, config sections,
captions and report section (:mod:`studies.registry`, which finds the studies by scanning this
package).  File output lives in :mod:`studies.output`; the load-step scenario and the logs call
in :mod:`studies.common`; config validation in :mod:`studies.settings`.
"""

import os as _os

# One BLAS thread, as the pipeline's jobs use (Snakefile): a study run on its own
# (``python -m studies.<name>``) then writes the same bytes as the pipeline.  LAPACK's threaded
# kernels sum in another order (the stiff integrator's LU moved the drive-cycle tables by ~1e-10
# relative).  Takes effect only if numpy is not imported yet; set the variables yourself to override.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    _os.environ.setdefault(_var, "1")
