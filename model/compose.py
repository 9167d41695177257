"""Composition of subsystems by signal name: python-control's ``interconnect``, with the project's bookkeeping.

::

    sys = compose([battery(p), drivetrain(p)],
                  connections=[("drivetrain.Va", "battery.Vterm"), ("battery.iL", "drivetrain.ia")],
                  inputs={"Voc": "battery.Voc", "T_load": "drivetrain.T_load"},
                  outputs={"Vc": "battery.Vc", "ia": "drivetrain.ia", ...},
                  states=["Vc", "ia", "wm", "SOC"], name="unified_paper")

``connections`` are ``(input, output)`` pairs of qualified signal names (``subsystem.signal``);
``inputs`` and ``outputs`` name the composed system's signals and say which subsystem signal each
one is (an output may also be a subsystem *input*, e.g. the battery current ``battery.iL``).
``states`` fixes the state order (short names when unique, else ``subsystem.state``); default:
subsystem order.

The result is a ``StateSpace`` when every part is linear, else a ``NonlinearIOSystem`` (one
``rhs`` and ``output`` over the ordered state), and carries

- ``physics``: the parts' :class:`model.physics.Physics`, names qualified, connected inputs noted;
- ``signals``: every qualified signal of every part (its inputs, outputs and states), and
  ``signal_rows`` (linear systems: ``signal = row @ [x; u]``, exact) or ``probe(t, x, u)``
  (nonlinear: all signals at once), which the energy balance, logs and metrics read.

A state permutation is an exact similarity, and the interconnection's products are by the parts'
own matrices: the unified model equals the paper's hand-written Fig. 3 matrices to rounding.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping, Sequence
import control as ct
import numpy as np

from .physics import Physics

__all__ = ["compose", "signal_names", "is_linear", "interconnect_matrices", "interconnect_system"]


def is_linear(sys) -> bool:
    """A python-control ``StateSpace``: composed by ``interconnect`` and simulated exactly; anything
    else is nonlinear (composed by the evaluator below, integrated by :func:`model.simulate`)."""
    return isinstance(sys, ct.StateSpace)


def _qualified_states(parts) -> list[tuple[str, str]]:
    return [(s.name, x) for s in parts for x in s.state_labels]


def signal_names(parts) -> list[str]:
    """Every qualified signal of the parts: inputs, outputs, then states that are not outputs."""
    out = []
    for s in parts:
        for name in list(s.input_labels) + list(s.output_labels):
            q = f"{s.name}.{name}"
            if q not in out:
                out.append(q)
        out += [f"{s.name}.{x}" for x in s.state_labels if f"{s.name}.{x}" not in out]
    return out


def _merge_physics(parts, connected: set[str]) -> Physics:
    terms, stores, cond, charge = {}, {}, [], None
    short_t = [k for s in parts for k in getattr(s, "physics", Physics()).terms]
    short_s = [k for s in parts for k in getattr(s, "physics", Physics()).stores]
    for s in parts:
        ph = getattr(s, "physics", None)
        if ph is None:
            continue
        q = ph.qualified(s.name)
        for k, t in q.terms.items():
            terms[k if short_t.count(k) == 1 else f"{s.name}.{k}"] = t
        for k, f in q.stores.items():
            stores[k if short_s.count(k) == 1 else f"{s.name}.{k}"] = f
        cond += list(q.conditioning)
        charge = charge or q.charge
    return Physics(terms=terms, stores=stores, conditioning=tuple(cond), charge=charge, connected=frozenset(connected))


def compose(parts: Sequence, connections: Sequence[tuple[str, str]], inputs: Mapping[str, str],
            outputs: Mapping[str, str], states: Sequence[str] | None = None, name: str | None = None):
    """Interconnect ``parts`` by name; see the module docstring."""
    parts = list(parts)
    names = [s.name for s in parts]
    if len(set(names)) != len(names):
        raise ValueError(f"subsystem names must be distinct, got {names}")
    signals = signal_names(parts)
    for q in list(inputs.values()) + list(outputs.values()) + [c for pair in connections for c in pair]:
        if q not in signals:
            raise ValueError(f"{q!r}: not a signal of the subsystems; have {signals}")
    qstates = _qualified_states(parts)
    # probe: every qualified input/output of every part, so that all signals are known
    io_signals = [f"{p.name}.{x}" for p in parts for x in list(p.input_labels) + list(p.output_labels)]
    io_signals = list(dict.fromkeys(io_signals))
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*[Uu]nused.*")
        probe = ct.interconnect(parts, connections=[list(c) for c in connections], inplist=list(inputs.values()),
                                inputs=list(inputs), outlist=io_signals, name=(name or "composed") + "_probe")
    # state order
    short = [x for _, x in qstates]
    labels = [x if short.count(x) == 1 else f"{s}.{x}" for s, x in qstates]
    order = list(states) if states is not None else labels
    if sorted(order) != sorted(labels):
        raise ValueError(f"states = {order}: must be a permutation of {labels}")
    perm = [labels.index(x) for x in order]                  # new state i is old state perm[i]
    n, m = len(perm), len(inputs)
    # signal rows / probe over the ordered state
    io_index = {q: i for i, q in enumerate(io_signals)}
    state_index = {f"{s}.{x}": perm.index(j) for j, (s, x) in enumerate(qstates)}
    connected = {c[0] for c in connections}
    physics = _merge_physics(parts, connected)
    out_names, out_q = list(outputs), list(outputs.values())
    if all(is_linear(s) for s in parts):
        A, B = np.asarray(probe.A, float), np.asarray(probe.B, float)
        C, D = np.asarray(probe.C, float), np.asarray(probe.D, float)
        A, B, C = A[np.ix_(perm, perm)], B[perm], C[:, perm]
        rows = {}
        for q in signals:
            if q in io_index:
                rows[q] = np.concatenate([C[io_index[q]], D[io_index[q]]])
            else:
                r = np.zeros(n + m)
                r[state_index[q]] = 1.0
                rows[q] = r
        Cy = np.array([rows[q][:n] for q in out_q]).reshape(len(out_q), n)
        Dy = np.array([rows[q][n:] for q in out_q]).reshape(len(out_q), m)
        sys = ct.ss(A, B, Cy, Dy, states=order, inputs=list(inputs), outputs=out_names, name=name)
        sys.signal_rows = rows
    else:
        ev = _Evaluator(parts, connections, inputs, qstates, perm)
        pick = list(out_q)

        def rhs(t, x, u, params=None):
            return ev.rhs(t, x, u)

        def out(t, x, u, params=None):
            vals = ev.signals(t, x, u)
            return np.array([vals[q] for q in pick])

        sys = ct.nlsys(rhs, out, states=order, inputs=list(inputs), outputs=out_names, name=name)
        sys.probe = ev.signals
    sys.physics = physics
    sys.signals = signals
    sys.parts = tuple(names)
    return sys


class _Evaluator:
    """The interconnection evaluated in plain numpy (complex numbers pass through, so the
    complex-step linearisation of :func:`model.simulate.linearize` is exact).

    python-control's ``InterconnectedSystem`` casts its internal signals to float; this does not.
    The parts' outputs are swept in order until the connected inputs stop changing: exact after
    at most one sweep per part when there is no algebraic loop (a loop raises ``ValueError``).
    """

    def __init__(self, parts, connections, inputs, qstates, perm):
        self.parts = parts
        self.src = {dst: src for dst, src in connections}               # input <- output
        self.ext = {q: i for i, q in enumerate(inputs.values())}         # input <- external input index
        self.slices, k = [], 0
        for p in parts:
            self.slices.append(slice(k, k + p.nstates))
            k += p.nstates
        self.inv = np.argsort(perm)                                      # old order from the new one
        self.perm = list(perm)
        self.linear = [isinstance(p, ct.StateSpace) for p in parts]
        self.mats = [tuple(np.asarray(m, float) for m in (p.A, p.B, p.C, p.D)) if lin else None
                     for p, lin in zip(parts, self.linear)]

    def _out(self, i, t, x, u):
        if self.linear[i]:
            A, B, C, D = self.mats[i]
            return C @ x + D @ u
        return np.asarray(self.parts[i].output(t, x, u))

    def _dyn(self, i, t, x, u):
        if self.linear[i]:
            A, B, C, D = self.mats[i]
            return A @ x + B @ u
        return np.asarray(self.parts[i].dynamics(t, x, u))

    def _solve(self, t, x_new, u):
        x = np.asarray(x_new)[self.inv]
        dtype = np.result_type(x, np.asarray(u), float)
        xs = [x[s] for s in self.slices]
        ins = [np.zeros(p.ninputs, dtype) for p in self.parts]
        outs = [np.zeros(p.noutputs, dtype) for p in self.parts]
        for i, p in enumerate(self.parts):
            for j, name in enumerate(p.input_labels):
                q = f"{p.name}.{name}"
                if q in self.ext:
                    ins[i][j] = u[self.ext[q]]
        index = {p.name: i for i, p in enumerate(self.parts)}
        for sweep in range(len(self.parts) + 2):
            changed = False
            for i, p in enumerate(self.parts):
                for j, name in enumerate(p.input_labels):
                    src = self.src.get(f"{p.name}.{name}")
                    if src is not None:
                        sp, sn = src.split(".", 1)
                        k = index[sp]
                        v = outs[k][list(self.parts[k].output_labels).index(sn)]
                        if v != ins[i][j]:
                            ins[i][j], changed = v, True
                y = self._out(i, t, xs[i], ins[i])
                if np.any(y != outs[i]):
                    outs[i], changed = y, True
            if not changed:
                return xs, ins, outs
        raise ValueError("the interconnection has an algebraic loop that did not settle; break it with a state")

    def rhs(self, t, x, u):
        xs, ins, _ = self._solve(t, x, u)
        dx = np.concatenate([self._dyn(i, t, xs[i], ins[i]) for i in range(len(self.parts))])
        return dx[self.perm]

    def signals(self, t, x, u) -> dict:
        xs, ins, outs = self._solve(t, x, u)
        vals = {}
        for i, p in enumerate(self.parts):
            for j, name in enumerate(p.input_labels):
                vals[f"{p.name}.{name}"] = ins[i][j]
            for j, name in enumerate(p.output_labels):
                vals[f"{p.name}.{name}"] = outs[i][j]
            for j, name in enumerate(p.state_labels):
                vals.setdefault(f"{p.name}.{name}", xs[i][j])
        return vals


def _bmm(X: np.ndarray, Y: np.ndarray, xnz: np.ndarray, ynz: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Batched product in component-major layout: ``X (r, k, ...)``, ``Y (k, c, ...)`` -> ``(r, c, ...)``,
    with the structural non-zero patterns ``xnz (r, k)``, ``ynz (k, c)`` of the factors; returns the
    product and its pattern.

    One vector operation per structurally non-zero pair of entries (the zero entries of a selection
    matrix or of a block structure are skipped, and found once, not per product): for the small
    matrices of a subsystem and a batch of 1e6 parameter sets this is ~10x faster than numpy's
    stacked ``matmul``."""
    r, k = X.shape[:2]
    c = Y.shape[1]
    batch = np.broadcast_shapes(X.shape[2:], Y.shape[2:])
    out = np.empty((r, c) + batch)
    onz = np.zeros((r, c), bool)
    for i in range(r):
        for j in range(c):
            terms = [q for q in range(k) if xnz[i, q] and ynz[q, j]]
            if not terms:
                out[i, j] = 0.0
                continue
            onz[i, j] = True
            out[i, j] = X[i, terms[0]] * Y[terms[0], j]
            for q in terms[1:]:
                out[i, j] += X[i, q] * Y[q, j]
    return out, onz


def _pattern(X: np.ndarray) -> np.ndarray:
    """Structural non-zero pattern ``(rows, cols)`` of a component-major batch ``X (rows, cols, ...)``."""
    return np.any(X.reshape(X.shape[0], X.shape[1], -1) != 0, axis=2)


def interconnect_matrices(parts, connections: Sequence[tuple[str, str]], inputs: Mapping[str, str],
                          states: Sequence[str] | None = None,
                          batch_last: bool = False) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """``(A, B, state_names)`` of :func:`interconnect_system` (no outputs)."""
    A, B, _, _, order = interconnect_system(parts, connections, inputs, {}, states, batch_last)
    return A, B, order


def interconnect_system(parts, connections: Sequence[tuple[str, str]], inputs: Mapping[str, str],
                        outputs: Mapping[str, str], states: Sequence[str] | None = None,
                        batch_last: bool = False):
    """``(A, B, C, D, state_names)`` of the composition of *batches* of linear parts, in plain numpy.

    ``parts``: ``[(name, states, inputs, outputs, (A, B, C, D))]`` with matrices of shape
    ``(..., rows, cols)`` (a batch of parameter sets, e.g. from :func:`model.subsystems.battery_matrices`
    on arrays); ``connections``, ``inputs`` and ``states`` as for :func:`compose`.  The algebra is
    python-control's: ``u_int = K y + E u``, ``y = C x + D u_int``, so
    ``A = A_blk + B_blk M K C_blk`` and ``B = B_blk M E`` with ``M = (I - K D_blk)^-1`` (a finite
    series when there is no algebraic loop).  Used where thousands of parameter sets are composed
    at once (:func:`model.modes.sweep_poles`); :func:`compose` is the single-system path.
    ``outputs`` maps output names to qualified part outputs (``{"Vterm": "battery.Vterm"}``), as
    for :func:`compose`: ``y = C x + D u`` with ``C = (C_blk + D_blk M K C_blk)[rows]`` and
    ``D = (D_blk M E)[rows]``.  Returns ``A (..., n, n)``, ``B (..., n, m)``, ``C (..., p, n)``,
    ``D (..., p, m)``; with ``batch_last``, the batch axes last (``A (n, n, ...)``: the working
    layout, every entry a contiguous vector over the batch).
    """
    names = [p[0] for p in parts]
    # component-major layout (rows, cols, batch...): every entry a contiguous vector over the batch
    mats = [tuple(np.moveaxis(np.asarray(m, float), (-2, -1), (0, 1)) for m in p[4]) for p in parts]
    batch = np.broadcast_shapes(*(m.shape[2:] for ms in mats for m in ms))
    nx = [len(p[1]) for p in parts]
    nu = [len(p[2]) for p in parts]
    ny = [len(p[3]) for p in parts]
    X, U, Y = sum(nx), sum(nu), sum(ny)
    ox, ou, oy = np.cumsum([0] + nx), np.cumsum([0] + nu), np.cumsum([0] + ny)
    Ab = np.zeros((X, X) + batch)
    Bb = np.zeros((X, U) + batch)
    Cb = np.zeros((Y, X) + batch)
    Db = np.zeros((Y, U) + batch)
    for i, (A, B, C, D) in enumerate(mats):
        Ab[ox[i]:ox[i + 1], ox[i]:ox[i + 1]] = A
        Bb[ox[i]:ox[i + 1], ou[i]:ou[i + 1]] = B
        Cb[oy[i]:oy[i + 1], ox[i]:ox[i + 1]] = C
        Db[oy[i]:oy[i + 1], ou[i]:ou[i + 1]] = D

    def idx(q, which):
        part, sig = q.split(".", 1)
        i = names.index(part)
        labels = parts[i][2] if which == "in" else parts[i][3]
        if sig not in labels:
            raise ValueError(f"{q!r}: not an {which}put of {part}")
        return (ou if which == "in" else oy)[i] + list(labels).index(sig)

    K = np.zeros((U, Y) + (1,) * len(batch))
    for dst, src in connections:
        K[idx(dst, "in"), idx(src, "out")] = 1.0
    E = np.zeros((U, len(inputs)) + (1,) * len(batch))
    for j, q in enumerate(inputs.values()):
        E[idx(q, "in"), j] = 1.0
    nzK, nzE, nzA, nzB, nzC, nzD = (_pattern(X) for X in (K, E, Ab, Bb, Cb, Db))
    KD, nzKD = _bmm(K, Db, nzK, nzD)               # (U, U, batch)
    M = np.zeros((U, U) + batch)
    for i in range(U):
        M[i, i] = 1.0
    nzM = np.eye(U, dtype=bool)
    term, nzT = M, nzM
    for _ in range(U + 1):                          # (I - KD)^-1 = I + KD + (KD)^2 + ... (nilpotent: no loop)
        term, nzT = _bmm(term, KD, nzT, nzKD)
        if not nzT.any():
            break
        M = M + term
        nzM = nzM | nzT
    else:
        raise ValueError("the interconnection has an algebraic loop; interconnect_matrices needs none")
    BM, nzBM = _bmm(Bb, M, nzB, nzM)
    KC, nzKC = _bmm(K, Cb, nzK, nzC)
    BMKC, _ = _bmm(BM, KC, nzBM, nzKC)
    A = Ab + BMKC
    B, _ = _bmm(BM, E, nzBM, nzE)
    rows = [idx(q, "out") for q in outputs.values()]
    if rows:
        Cs, Ds, nzCs, nzDs = Cb[rows], Db[rows], nzC[rows], nzD[rows]
        DM, nzDM = _bmm(Ds, M, nzDs, nzM)
        DMKC, _ = _bmm(DM, KC, nzDM, nzKC)
        C = Cs + DMKC
        D, _ = _bmm(DM, E, nzDM, nzE)
    else:
        C, D = np.zeros((0, X) + batch), np.zeros((0, len(inputs)) + batch)
    short = [x for p in parts for x in p[1]]
    labels = [x if short.count(x) == 1 else f"{p[0]}.{x}" for p in parts for x in p[1]]
    order = list(states) if states is not None else labels
    perm = [labels.index(x) for x in order]
    A, B, C = A[perm][:, perm], B[perm], C[:, perm]
    if batch_last:
        return A, B, C, D, order
    last = lambda X: np.moveaxis(X, (0, 1), (-2, -1))   # noqa: E731
    return last(A), last(B), last(C), last(D), order
