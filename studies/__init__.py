"""The studies of the paper, one module each; each is a thin caller of :mod:`model`.

Every study module has a pure ``compute(p, settings)`` returning tables (pandas), a
``main(config, outputs, config_text=None)`` entry that the Snakefile calls with the config and its
output paths, and a declaration ``STUDY = registry.Study(...)`` of its outputs, config sections,
captions and report section (:mod:`studies.registry`, which finds the studies by scanning this
package).  File output lives in :mod:`studies.output`; the load-step scenario and the logs call
in :mod:`studies.common`; config validation in :mod:`studies.settings`.

Layers, each importing only those before it (at every level, imports inside functions included;
``tests/test_layout.py``): :mod:`studies.registry` (the declarations; imports no module of the
package: it finds the studies by name at run time); :mod:`studies.settings` (the generic config
rules; it runs each study's own ``check_settings`` / ``check_parameters`` through the registry);
:mod:`studies.cli` (one study on the command line); the studies (each with its config rules
beside its ``STUDY``); the report, check and manifest.  :mod:`studies.output` is the output layer
under the studies; in it the logs' schema (:mod:`studies.output.log_schema`) is a leaf that the
MCAP and Rerun writers import.  No module over 400 lines, no private name imported from another
module.
"""

import os as _os

# One BLAS thread, as the pipeline's jobs use (Snakefile): a study run on its own
# (``python -m studies.<name>``) then writes the same bytes as the pipeline.  LAPACK's threaded
# kernels sum in another order (the stiff integrator's LU moved the drive-cycle tables by ~1e-10
# relative).  Takes effect only if numpy is not imported yet; set the variables yourself to override.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    _os.environ.setdefault(_var, "1")


def matplotlib_config_dir() -> str:
    """Where the project's runs keep matplotlib's config and font cache instead of ``~/.config`` and
    ``~/.cache``: ``.snakemake/matplotlib`` in the project checkout (beside the Snakefile, ignored by
    git), else (an installed copy) a folder of the user's temporary directory."""
    import tempfile
    from pathlib import Path

    root = Path(__file__).resolve().parent.parent
    if (root / "Snakefile").is_file():
        return str(root / ".snakemake" / "matplotlib")
    uid = getattr(_os, "getuid", lambda: "")()
    return str(Path(tempfile.gettempdir()) / f"ev-powertrain-matplotlib{'-' if uid != '' else ''}{uid}")


# ``python -m studies.<name>`` / ``python -m studies.identify`` / ``python -m studies``: a command of
# this package, which imports matplotlib (through python-control) right after this file.  Keep its
# config and font cache out of the home directory, as the pipeline does (Snakefile); matplotlib
# reads MPLCONFIGDIR once, at import, so it is set here, before.  While ``-m`` locates the module,
# ``sys.argv[0]`` is ``"-m"`` (Python's documentation of ``-m``): a plain ``import studies`` (a
# notebook, the tests) leaves the user's matplotlib configuration alone.  Set MPLCONFIGDIR yourself
# to override.
import sys as _sys

if _sys.argv[:1] == ["-m"]:
    _os.environ.setdefault("MPLCONFIGDIR", matplotlib_config_dir())
