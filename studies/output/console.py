"""The pipeline's console: Snakemake's job lines without its file lists.

Snakemake prints a block per job (``localrule check:``, ``input:``, ``output:``, ``log:``,
``jobid:``, ``reason:``, ...).  Here ``input:`` lists a study's code, data and every upstream
table (up to ~2 000 characters a line) and ``reason:`` repeats those lists ("Input files updated
by another job: ...").  None of its options removes only those: ``--quiet rules`` drops the whole
block, ``--quiet reason`` the reason but not the inputs, and a rule's ``message:`` would replace
the block rule by rule.  So the Snakefile calls :func:`install` as it is read, which puts a
formatter on Snakemake's console handler (``DefaultStreamHandler``) only:

- the ``input:`` line of a job block is dropped;
- a file list inside ``reason:`` is shortened to its first file and a count;
- after a successful run (:func:`finish`, from the Snakefile's ``onsuccess``), Snakemake's own two
  closing lines ("Complete log(s): ...", "Elapsed time: ...") are left off the console, so that
  the run ends with the results check's summary line and the report's path (``finish`` prints
  the log's path and the elapsed time first).

Snakemake's log file (``.snakemake/log/*.snakemake.log``) is written by another handler and keeps
everything, input lists included; ``snakemake --summary`` and ``--detailed-summary`` list the
files as usual.  Nothing here changes what a job does or writes.
"""

from __future__ import annotations

import logging
import re

__all__ = ["install", "finish", "shorten_reason", "job_block"]

#: a reason clause "Label: a, b, c" (clauses are separated by "; ")
_CLAUSE = re.compile(r"^(?P<label>[^:]+): (?P<files>.+)$")
_state = {"finished": False}


def shorten_reason(reason: str) -> str:
    """``reason`` with every file list of more than one file shortened to ``first, ... (N files)``."""
    out = []
    for clause in str(reason).split("; "):
        m = _CLAUSE.match(clause)
        files = m.group("files").split(", ") if m else []
        if len(files) > 1:
            clause = f"{m.group('label')}: {files[0]}, ... ({len(files)} files)"
        out.append(clause)
    return "; ".join(out)


def job_block(text: str) -> str:
    """A formatted job block without its ``input:`` line and with its ``reason:`` shortened."""
    lines = []
    for line in text.split("\n"):
        stripped = line.lstrip()
        if stripped.startswith("input: "):
            continue
        if stripped.startswith("reason: "):
            indent = line[:len(line) - len(stripped)]
            line = indent + "reason: " + shorten_reason(stripped[len("reason: "):])
        lines.append(line)
    return "\n".join(lines)


def _console_formatter(base: logging.Formatter) -> logging.Formatter:
    """A formatter of Snakemake's own class (same quiet settings) that shortens job blocks."""
    from snakemake.logging import LogEvent, get_event

    class Console(type(base)):
        def format(self, record):
            text = super().format(record)
            if get_event(record) == LogEvent.JOB_INFO:
                return job_block(text)
            return text

    new = Console.__new__(Console)
    new.__dict__.update(base.__dict__)
    return new


class _AfterSuccess(logging.Filter):
    """Leaves Snakemake's closing lines off the console once :func:`finish` has printed its own."""

    def filter(self, record):
        if not _state["finished"]:
            return True
        msg = str(record.msg or "")
        return not (msg.startswith("Complete log(s): ") or msg.startswith("Elapsed time: "))


def install() -> bool:
    """Shorten Snakemake's console output (see the module docstring); True if its console handler
    was found (a run of ``snakemake``), False otherwise (nothing changed)."""
    try:
        from snakemake.logging import logger
    except ImportError:        # pragma: no cover - the Snakefile always runs inside Snakemake
        return False
    found = False
    for handler in list(getattr(logger, "handlers", [])):
        if getattr(handler, "name", None) == "DefaultStreamHandler" and handler.formatter is not None:
            if not getattr(handler, "_ev_console", False):
                handler.setFormatter(_console_formatter(handler.formatter))
                handler.addFilter(_AfterSuccess())
                handler._ev_console = True
            found = True
    return found


def finish(lines: list[str], logfiles=(), elapsed=None) -> None:
    """Print the run's closing lines (``lines`` last) after Snakemake's log path and elapsed time,
    and keep Snakemake's own copies of those two off the console."""
    import os

    head = []
    if logfiles:
        head.append(f"Complete log (with every job's input files): {', '.join(os.path.abspath(p) for p in logfiles)}")
    if elapsed is not None:
        head.append(f"Elapsed time: {elapsed}")
    for line in head + list(lines):
        print(line, flush=True)
    _state["finished"] = True
