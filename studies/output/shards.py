"""Shard files: the parts of a sharded study (``STUDY.shards``) that its shard jobs write and its
own rule merges (under ``{results}/.pipeline/shards/<study>/<count>/``, not declared outputs).

Two formats, both NumPy without pickles and both written through :func:`atomic_write` (a shard
job interrupted midway leaves no partial file under the final name):

- :func:`save_columns` / :func:`load_columns`: named float columns of equal length, one
  structured ``.npy`` (exact binary floats; the header names the columns); the Monte Carlo
  samples (:mod:`studies.monte_carlo`);
- :func:`save_rows` / :func:`load_rows`: table rows (``{column: str, int or float}``) and at most
  one :class:`model.Simulation` without its system (its arrays, signal names and metadata as
  JSON), one NumPy zip archive; the drive-cycle runs (:mod:`studies.drive_cycles`).

Why here: the output layer holds the code of every file the pipeline writes; the studies say
what goes into a shard and how the merged parts are checked and ordered.
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Sequence

import numpy as np

from model.core.simulate import Simulation

from .files import atomic_write

__all__ = ["save_columns", "load_columns", "save_rows", "load_rows", "SIM_ARRAYS", "SIM_NAMES"]

#: The arrays and the signal-name tuples of a :class:`model.Simulation` a rows file keeps.
SIM_ARRAYS = ("t", "u", "x", "y")
SIM_NAMES = ("inputs", "states", "outputs")


def save_columns(columns: dict[str, np.ndarray], path: str) -> None:
    """``{name: float array}`` (equal lengths) as one structured ``.npy`` at ``path``."""
    keys = list(columns)
    arr = np.empty(len(columns[keys[0]]), dtype=[(k, "<f8") for k in keys])
    for k in keys:
        arr[k] = columns[k]

    def write(tmp):
        with open(tmp, "wb") as f:              # a file object: np.save would append ".npy" to a name
            np.save(f, arr, allow_pickle=False)

    atomic_write(path, write)


def load_columns(paths: Iterable[str], keys: Sequence[str], head: int | None = None,
                 head_keys: Iterable[str] = ()) -> dict[str, np.ndarray]:
    """The columns ``keys`` of the files ``paths``, concatenated in order.  With ``head``, the
    columns ``head_keys`` stop after the first ``head`` rows (the rest are read whole): a merge
    then holds only what it uses of the large columns."""
    head_keys = set(head_keys)
    cols: dict[str, list[np.ndarray]] = {k: [] for k in keys}
    have = 0
    for path in paths:
        arr = np.load(path, mmap_mode="r", allow_pickle=False)
        for k in keys:
            if k in head_keys and head is not None:
                if have < head:
                    cols[k].append(np.array(arr[k][:head - have]))
            else:
                cols[k].append(np.array(arr[k]))
        have += len(arr)
    return {k: np.concatenate(v) if v else np.empty(0) for k, v in cols.items()}


def _kind(value) -> str:
    if isinstance(value, str):
        return "str"
    return "int" if isinstance(value, (int, np.integer)) and not isinstance(value, bool) else "float"


def save_rows(rows: list[dict], sim: Simulation | None, path: str) -> None:
    """``rows`` and ``sim`` (or ``None``) as one NumPy zip archive at ``path`` (the ``.npy`` name the
    Snakefile gives is kept): per row its column names, the kind of each value (``str``, ``int``,
    ``float``), its numbers (exact binary floats) and its strings; the simulation's arrays
    (:data:`SIM_ARRAYS`), signal names (:data:`SIM_NAMES`) and metadata (JSON)."""
    arrays: dict[str, np.ndarray] = {"rows": np.array(len(rows))}
    for i, row in enumerate(rows):
        kinds = [_kind(v) for v in row.values()]
        arrays[f"row{i}_keys"] = np.array(list(row), dtype=str)
        arrays[f"row{i}_kinds"] = np.array(kinds, dtype=str)
        arrays[f"row{i}_text"] = np.array([v for v, k in zip(row.values(), kinds) if k == "str"], dtype=str)
        arrays[f"row{i}_values"] = np.array([np.nan if k == "str" else float(v) for v, k in zip(row.values(), kinds)])
    if sim is not None:
        for k in SIM_ARRAYS:
            arrays[f"sim_{k}"] = np.asarray(getattr(sim, k))
        for k in SIM_NAMES:
            arrays[f"sim_{k}"] = np.array(list(getattr(sim, k)), dtype=str)
        arrays["sim_meta"] = np.array(json.dumps(sim.meta, sort_keys=True, default=float))

    def write(tmp):
        with open(tmp, "wb") as f:              # a file object: np.savez would append ".npz" to a name
            np.savez(f, **arrays)

    atomic_write(path, write)


def load_rows(paths: Iterable[str]) -> tuple[list[dict], Simulation | None]:
    """Every row of the files ``paths``, in order, and the simulation of the last file that has one
    (``None`` if none has; its ``system`` is ``None``)."""
    rows, sim = [], None
    for path in paths:
        with np.load(path, allow_pickle=False) as z:
            for i in range(int(z["rows"])):
                text = iter(str(s) for s in z[f"row{i}_text"])
                rows.append({str(key): next(text) if kind == "str" else int(x) if kind == "int" else float(x)
                             for key, kind, x in zip(z[f"row{i}_keys"], z[f"row{i}_kinds"], z[f"row{i}_values"])})
            if "sim_t" in z:
                sim = Simulation(**{k: z[f"sim_{k}"] for k in SIM_ARRAYS},
                                 **{k: tuple(str(n) for n in z[f"sim_{k}"]) for k in SIM_NAMES},
                                 meta=json.loads(str(z["sim_meta"])), system=None)
    return rows, sim
