"""Precision without ``np.longdouble``: the float64-only (double-double) path of ``model.core.zoh``.

``np.longdouble`` is plain float64 on Windows and macOS arm64; there ``model.core.zoh`` carries its extra
precision in double-double float64 instead (module docstring of ``model/zoh.py``).  On this machine
(x86_64, x87 extended ``np.longdouble``) the switch ``model.core.zoh.FLOAT64_ONLY = True`` (or
``EV_FLOAT64_ONLY=1``) forces that path, so it is tested here: against an independent reference
(the exact recurrence in 50-digit ``decimal`` arithmetic, exact integer sums), against the
``np.longdouble`` path, with the accuracy tests of ``tests/test_simulate.py`` and
``tests/test_energy.py`` and the golden tables.  Each check is shown to fail for plain float64
arithmetic (the same kernels with the error terms of the double-double operations dropped).
"""

from __future__ import annotations

import itertools
from decimal import Decimal, localcontext

import numpy as np
import pytest

import model
import test_energy as te
import test_golden as tg
import test_simulate as ts
from conftest import run_entry_point
from model.analysis import energy
from model.core import zoh

EPS = float(np.finfo(float).eps)
X87 = np.finfo(np.longdouble).nmant == 63
PATHS = ["longdouble", "float64"]
#: Sample error bound against the exact recurrence: a few ulps of the value (the float64 dot
#: product that adds the samples' small terms to ``z0``, ~400 V for ``Vc``, rounds a few times at
#: that size; 2-3 ulps measured in both paths, a quarter of the bound, with room for another BLAS
#: kernel's summation order) plus a few eps of the signal's excursion.  Plain float64 exceeds it
#: 11-fold (``ia``: 379 ulps after 1e6 steps; ``Vc``: 23 ulps of 400 V, 2.9-fold).
ULPS, EXCURSION_EPS = 8.0, 16.0


@pytest.fixture(params=PATHS)
def path(request, monkeypatch):
    """Each arithmetic in turn: ``np.longdouble`` (only where it is x87 extended) or double-double."""
    if request.param == "longdouble" and not X87:
        pytest.skip("np.longdouble is not x87 extended here: both paths are the float64 one")
    monkeypatch.delenv("EV_FLOAT64_ONLY", raising=False)
    monkeypatch.setattr(zoh, "FLOAT64_ONLY", request.param == "float64")
    return request.param


class _Spy:
    """Counts the calls of the two block builders of ``model.core.zoh.run_blocks``."""

    def __init__(self, monkeypatch):
        self.calls = {"dd": 0, "ld": 0}
        for key, name in (("dd", "_blocks_dd"), ("ld", "_blocks_ld")):
            real = getattr(zoh, name)

            def counted(*a, _real=real, _key=key, **k):
                self.calls[_key] += 1
                return _real(*a, **k)

            monkeypatch.setattr(zoh, name, counted)


@pytest.fixture
def float64_only(monkeypatch):
    """The float64 path forced, and a spy that proves it ran: ``spy.calls["ld"]`` stays 0."""
    monkeypatch.delenv("EV_FLOAT64_ONLY", raising=False)
    monkeypatch.setattr(zoh, "FLOAT64_ONLY", True)
    return _Spy(monkeypatch)


def _plain_float64(monkeypatch):
    """Drop the error terms of the error-free transformations: double-double becomes float64."""
    monkeypatch.setattr(zoh, "_two_sum", lambda a, b: (a + b, np.zeros_like(a + b)))
    monkeypatch.setattr(zoh, "_fast_two_sum", lambda a, b: (a + b, np.zeros_like(a + b)))
    monkeypatch.setattr(zoh, "_two_prod", lambda a, b: (a * b, np.zeros_like(a * b)))


# ------------------------------------------------------------------------------ the switch
def test_the_switch_selects_the_arithmetic(monkeypatch):
    monkeypatch.delenv("EV_FLOAT64_ONLY", raising=False)
    monkeypatch.setattr(zoh, "FLOAT64_ONLY", None)
    assert zoh.extended_precision() is X87                    # automatic: longdouble only where x87
    for env, setting, extended in (("1", None, False), ("0", None, X87), ("", None, X87),
                                   ("1", False, X87), ("0", True, False), ("", True, False)):
        monkeypatch.setenv("EV_FLOAT64_ONLY", env)
        monkeypatch.setattr(zoh, "FLOAT64_ONLY", setting)
        assert zoh.extended_precision() is extended, (env, setting)
    monkeypatch.setattr(zoh, "FLOAT64_ONLY", None)
    monkeypatch.setenv("EV_FLOAT64_ONLY", "yes")
    with pytest.raises(ValueError, match="EV_FLOAT64_ONLY"):
        zoh.extended_precision()


@pytest.mark.skipif(not X87, reason="np.longdouble is not x87 extended: the float64 path is the only one")
def test_the_environment_variable_reaches_the_kernels(paper_params, monkeypatch):
    """``EV_FLOAT64_ONLY=1`` alone (the setting left at ``None``) runs every level on double-double;
    unset, every level runs on ``np.longdouble``."""
    monkeypatch.setattr(zoh, "FLOAT64_ONLY", None)
    spy = _Spy(monkeypatch)
    sys = model.unified(paper_params, "paper")
    t = np.linspace(0.0, 1.0, 20_001)
    u = model.step_inputs(t, 400.0, 0.0, 50.0, 0.5)
    x0 = model.initial_state_vector(paper_params)
    monkeypatch.setenv("EV_FLOAT64_ONLY", "1")
    model.simulate(sys, t, u, x0)
    assert spy.calls["dd"] >= 2 and spy.calls["ld"] == 0       # 20 000 steps: a top level and an inner one
    monkeypatch.delenv("EV_FLOAT64_ONLY")
    model.simulate(sys, t, u, x0)
    assert spy.calls["ld"] >= 1 and spy.calls["dd"] >= 2


# ------------------------------------------------- against the exact recurrence (decimal arithmetic)
def _dec(a):
    return [[Decimal(float(v)) for v in row] for row in np.atleast_2d(a)]


def _mm(X, Y):
    return [[sum(X[i][k] * Y[k][j] for k in range(len(Y))) for j in range(len(Y[0]))] for i in range(len(X))]


def _mv(X, v):
    return [sum(X[i][k] * v[k] for k in range(len(v))) for i in range(len(X))]


def _mpow(X, k):
    R = [[Decimal(int(i == j)) for j in range(len(X))] for i in range(len(X))]
    while k:
        if k & 1:
            R = _mm(R, X)
        X, k = _mm(X, X), k >> 1
    return R


def _exact_run(Ad, G, c, O, P, z0, segments, stride):
    """The recurrence ``s[k+1] = Ad s[k] + G u + c`` from ``s[0] = 0`` in 50-digit decimal arithmetic,
    the float64 inputs taken as exact, ``u`` constant on each ``(start, end, u)`` segment; sampled as
    ``z = O s + P u + z0`` every ``stride`` steps and at the end (no ``P u`` there, as ``run_blocks``).
    Powers of ``[[Ad, G u + c], [0, 1]]`` by squaring: no numpy, no blocks.  Returns (k, z, s[N])."""
    n = Ad.shape[0]
    with localcontext() as ctx:
        ctx.prec = 50
        Adl, Gl, Ol, Pl = _dec(Ad), _dec(G), _dec(O), _dec(P)
        cl, z0l = _dec(c)[0], _dec(z0)[0]
        s = [Decimal(0)] * n
        ks, zs = [], []
        for a, b, u in segments:
            ul = _dec(u)[0]
            d = [x + y for x, y in zip(_mv(Gl, ul), cl)]
            T = [row + [d[i]] for i, row in enumerate(Adl)] + [[Decimal(0)] * n + [Decimal(1)]]
            Ts, Pu = _mpow(T, stride), _mv(Pl, ul)
            for k in range(a, b, stride):
                ks.append(k)
                zs.append([float(x + y + w) for x, y, w in zip(_mv(Ol, s), Pu, z0l)])
                step = min(stride, b - k)
                s = _mv(Ts if step == stride else _mpow(T, step), s + [Decimal(1)])[:n]
        ks.append(segments[-1][1])
        zs.append([float(x + w) for x, w in zip(_mv(Ol, s), z0l)])
        return np.array(ks), np.array(zs), np.array([float(v) for v in s])


def _unified_run(p, N=1_000_000, h=1e-4, k_step=400_003):
    """The unified model (extended outputs) from its equilibrium at SOC = 1 and 10 N m, a step to
    60 N m at sample ``k_step``: ``run_blocks``'s arguments as ``model.core.simulate`` builds them, and the inputs."""
    sys = model.unified(p, "paper", extended=True)
    A, B, C, D = (np.asarray(m, float) for m in (sys.A, sys.B, sys.C, sys.D))
    x0, _ = model.equilibrium(sys, np.array([400.0, 10.0]), {"SOC": 1.0})
    Ad, phi1 = zoh.phi_matrices(A, h)
    n = A.shape[0]
    O, P = np.vstack([np.eye(n), C[n:]]), np.vstack([np.zeros((n, B.shape[1])), D[n:]])
    u = np.empty((N, 2))
    u[:k_step], u[k_step:] = [400.0, 10.0], [400.0, 60.0]
    return (Ad, phi1 @ B, phi1 @ (A @ x0), O, P, O @ x0), u, [(0, k_step, u[0]), (k_step, N, u[-1])]


@pytest.fixture(scope="module")
def exact_unified(paper_params):
    args, u, segments = _unified_run(paper_params)
    return args, u, _exact_run(*args, segments, stride=997)


def _excess(args, u, exact):
    """Worst sample error over the bound (<= 1 passes), and the end state's error over its bound."""
    ks, zref, sref = exact
    Z, s_end = zoh.run_blocks(*args, np.zeros(4), u)
    bound = ULPS * np.spacing(np.abs(zref)) + EXCURSION_EPS * EPS * np.abs(zref - zref[0]).max(axis=0)
    x_end = args[5][:4]                      # z0's state rows: x0
    end_bound = ULPS * np.spacing(np.abs(x_end + sref)) + EXCURSION_EPS * EPS * np.abs(sref)
    return np.max(np.abs(Z[ks] - zref) / bound), np.max(np.abs(s_end - sref) / end_bound)


def test_a_million_steps_equal_the_exact_recurrence(exact_unified, path):
    """SOC near 1 and ``Vc`` near ``Voc`` at full precision over 1e6 steps, in each arithmetic: every
    997th sample of the states and outputs within 8 ulps of the exact recurrence's value (plus 16
    eps of the signal's excursion), the end state likewise (measured: 2-3 ulps in both paths)."""
    sample, end = _excess(*exact_unified)
    assert sample <= 1.0, sample
    assert end <= 1.0, end


def test_plain_float64_misses_that_bound(exact_unified, float64_only, monkeypatch):
    """The check above can fail: the same kernels in plain float64 break the bound (11x measured)."""
    _plain_float64(monkeypatch)
    sample, end = _excess(*exact_unified)
    assert sample > 3.0 and end > 3.0, (sample, end)


# --------------------------------------------------------- the two paths through model.core.simulate
@pytest.mark.skipif(not X87, reason="np.longdouble is not x87 extended: no second path to compare with")
def test_float64_path_agrees_with_the_longdouble_path(paper_params, monkeypatch):
    """1e6 steps (the benchmark's run: startup, a load step half way): states and outputs of the
    two arithmetics within 4 ulps of the value plus 8 eps of the signal's excursion (measured: 1 ulp
    of ``Vc`` and SOC, 4e-16 of the excursion of ``ia`` and ``wm``: a quarter of the bound; plain
    float64 breaks it 15- to 130-fold), and the charge drawn (the running sum of
    :func:`model.core.zoh.running_sum`) likewise."""
    sys = model.unified(paper_params, "paper", extended=True)
    n = 1_000_000
    t = np.linspace(0.0, n * 1e-4, n + 1)
    u = model.step_inputs(t, 400.0, 0.0, 50.0, t[n // 2])
    x0 = model.initial_state_vector(paper_params)
    runs, spy = {}, _Spy(monkeypatch)
    for forced in (False, True):
        monkeypatch.setattr(zoh, "FLOAT64_ONLY", forced)
        sim = model.simulate(sys, t, u, x0)
        runs[forced] = (sim.x, sim.y, energy.charge_drawn(sim))
    for ref, got in zip(runs[False], runs[True]):
        excursion = np.abs(ref - ref[0]).max(axis=0)
        bound = 4 * np.spacing(np.abs(ref)) + 8 * EPS * excursion
        assert np.all(np.abs(got - ref) <= bound), np.max(np.abs(got - ref) / bound, axis=0)
    assert spy.calls["ld"] >= 1 and spy.calls["dd"] >= 1        # both arithmetics did run


# ------------------------------------------------------------------------------ running sums
def _exact_running_sum(x):
    """Every prefix sum of float64 ``x`` exactly (integers in units of the smallest exponent), then
    correctly rounded (Python's int division)."""
    fr = [v.as_integer_ratio() for v in x.tolist()]
    den = max(d for _, d in fr)
    acc = itertools.accumulate(num * (den // d) for num, d in fr)
    return np.array([0.0] + [a / den for a in acc])


def test_running_sum_is_within_an_ulp_of_the_exact_sum(path):
    """1e6 steps of an energy-like integrand (positive, mixed magnitudes, a sign change half way):
    every prefix within 1 ulp of the exact sum plus 1e-3 ulp of the sum of magnitudes (measured:
    correctly rounded in float64, within 1 ulp in np.longdouble), where plain ``np.cumsum`` is
    off by hundreds of ulps."""
    rng = np.random.default_rng(3)
    x = 0.1 + 1e-3 * rng.random(1_000_000) + 1e-9 * rng.standard_normal(1_000_000)
    x[500_000:] *= -0.7
    exact = _exact_running_sum(x)
    magnitude = np.concatenate([[0.0], np.cumsum(np.abs(x))])
    bound = np.spacing(np.abs(exact)) + 1e-3 * EPS * magnitude
    got = zoh.running_sum(x)
    assert np.all(np.abs(got - exact) <= bound), np.max(np.abs(got - exact) / bound)
    plain = np.concatenate([[0.0], np.cumsum(x)])
    assert np.max(np.abs(plain - exact) / bound) > 100       # the check can fail
    assert zoh.running_sum(np.empty(0)).tolist() == [0.0]
    with np.errstate(all="raise"):                             # a non-finite step propagates, silently
        assert zoh.running_sum(np.array([1.0, np.inf, 2.0])).tolist() == [0.0, 1.0, np.inf, np.inf]
    np.testing.assert_allclose(energy._cumsum(x[:1000]), got[:1001], rtol=4 * EPS)  # model.analysis.energy's running sum


# ---------------------------------------------- the existing accuracy promises, on the float64 path
PROMISES = {
    "soc_integral_3e5_steps": lambda p, cfg: ts.test_long_run_keeps_the_soc_integral_precise(p),
    "sequential_loop_unified": lambda p, cfg: ts.test_block_recurrence_equals_the_sequential_loop(p, "unified"),
    "sequential_loop_jordan": lambda p, cfg: ts.test_block_recurrence_equals_the_sequential_loop(p, "jordan"),
    "sequential_loop_unstable": lambda p, cfg: ts.test_block_recurrence_equals_the_sequential_loop(p, "unstable"),
    "forced_response_1e5_steps": lambda p, cfg: ts.test_agrees_with_forced_response_on_a_long_horizon(p),
    "double_pole": lambda p, cfg: ts.test_double_and_nearly_double_poles_are_exact(0.0),
    "nearly_double_pole": lambda p, cfg: ts.test_double_and_nearly_double_poles_are_exact(1e-9),
    "settles_on_the_equilibrium": lambda p, cfg: ts.test_long_run_settles_on_the_equilibrium(p),
    "soc_integral_of_the_current": lambda p, cfg: ts.test_soc_is_the_integral_of_the_current(p, "paper"),
    "broken_grid_outputs": lambda p, cfg: ts.test_outputs_in_any_order_with_feedthrough_on_a_broken_grid(
        p, "no state first"),
    "first_order_closed_form": lambda p, cfg: ts.test_first_order_step_is_the_closed_form(),
    "integrator_sums_exactly": lambda p, cfg: ts.test_pure_integrator_sums_the_held_input_exactly(),
    "energy_balance_startup": lambda p, cfg: te.test_energy_balance_closes(p, "paper", "startup", 50.0),
    "energy_balance_voc_step": lambda p, cfg: te.test_energy_balance_closes(p, "thevenin", "voc_step", 50.0),
    "energies_on_a_coarse_grid": lambda p, cfg: te.test_energies_are_cumulative_and_exact_on_a_coarse_grid(p),
    "energies_over_the_soc_horizon": lambda p, cfg: te.test_exact_energies_survive_the_soc_horizon_step(
        cfg, p, "paper"),
}


@pytest.mark.parametrize("promise", sorted(PROMISES))
def test_the_accuracy_promises_hold_in_float64(promise, paper_params, paper_config, float64_only):
    """The accuracy tests of ``tests/test_simulate.py`` and ``tests/test_energy.py`` (their
    tolerances unchanged), run with the float64 path forced; none reaches the ``np.longdouble`` kernels."""
    PROMISES[promise](paper_params, paper_config)
    assert float64_only.calls["dd"] >= 1 and float64_only.calls["ld"] == 0


@pytest.mark.parametrize("promise", ["sequential_loop_unified", "sequential_loop_unstable"])
def test_plain_float64_breaks_a_promise(promise, paper_params, paper_config, float64_only, monkeypatch):
    """Those promises can fail: with the error terms dropped, the blocked recurrence leaves the
    extended-precision step-by-step loop by more than its 1e-13 (the other promises, over 1e5 steps
    or fewer, hold even in plain float64: the 1e6-step check above is the sharper one)."""
    _plain_float64(monkeypatch)
    with pytest.raises(AssertionError):
        PROMISES[promise](paper_params, paper_config)


# ------------------------------------------------------------------------------ golden tables
@pytest.mark.pipeline
def test_golden_tables_hold_in_float64(tmp_path, monkeypatch):
    """The studies of the golden tables (in this process, ``EV_FLOAT64_ONLY=1``) match
    ``tests/reference/`` by ``tests/test_golden.py``'s own comparison (1e-6)."""
    monkeypatch.setattr(zoh, "FLOAT64_ONLY", None)
    monkeypatch.setenv("EV_FLOAT64_ONLY", "1")
    spy = _Spy(monkeypatch)
    results = tmp_path / "results"
    from studies import registry

    studies = sorted({s.name for s in registry.studies() for o in s.outputs.values() if o.golden})
    for name in studies:
        proc = run_entry_point("-m", "studies", "run", name, "--results", str(results))
        assert proc.returncode == 0, f"{name}: {proc.stderr[-3000:]}"
    assert spy.calls["dd"] > 0 and spy.calls["ld"] == 0
    for table in tg.TABLES:
        tg.test_table_matches_reference(results, table)
