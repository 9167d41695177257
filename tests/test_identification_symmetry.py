"""From the speed alone the unified model has an exact scaling symmetry, and identification flags every
parameter that moves along it, from several starts and noise seeds.

Why it is exact (paper formulation; ``iL = ia``):
    Cth Vc' = (Voc - Vc) / Rth - ia,   La ia' = Vc - (Rs + Ra) ia - Kv wm,   Jeq wm' = Kt ia - Beq wm - T_load.
Replace ``ia`` by ``ia / k`` and ``(Rs, Rth, Ra, La, Kt, Cth)`` by ``(k Rs, k Rth, k Ra, k La, k Kt, Cth / k)``:
every equation is the same one (each term of the first is divided by k, the second and third are unchanged),
so ``Vc``, ``wm`` and ``Vterm = Vc - Rs ia`` are unchanged and only ``ia`` (and SOC through ``ia / Qnom``) sees k.
In ln(theta) the direction is (1, 1, -1, 1, 1, 1): every one of those six moves one-for-one.
"""

import warnings

import numpy as np
import pytest

import model
from model.identification import powertrain_fit as ident
from studies.identification import start_parameters

SIX = ("Rs", "Rth", "Cth", "Ra", "La", "Kt")
NOISE_WM = 0.1


@pytest.fixture(scope="module")
def rig():
    """The reviewer's rig, shortened to 40 s (the symmetry is exact at any length; the tests stay affordable): a
    10-90 N m staircase plus six sines, 100 Hz; Cth 13 500 F, La 1.2 mH."""
    p = model.Parameters.paper().replace(Cth=13500.0, La=0.0012)
    t = model.time_grid(40.0, 0.01)
    stair = 10.0 + 10.0 * np.minimum(np.floor(t / (40.0 / 9)), 8)
    T = stair + sum(3.0 * np.sin(2 * np.pi * f * t + k) for k, f in enumerate((0.05, 0.13, 0.4, 1.1, 3.0, 9.0)))
    Voc = np.full(t.size, p.battery.Voc)
    clean = ident.predict(p, t, Voc, T, ("Vterm", "ia", "wm"))
    return p, t, Voc, T, clean


def _scaled(p, k):
    v = {**p.battery.to_mapping(), **p.drivetrain.to_mapping()}
    return p.replace(**{n: v[n] * k for n in SIX if n != "Cth"}, Cth=v["Cth"] / k)


def test_the_scaling_is_an_exact_symmetry_of_the_speed(rig):
    p, t, Voc, T, clean = rig
    for k in (0.6, 1.7):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", model.ParameterWarning)    # Kt != Kv once scaled
            other = ident.predict(_scaled(p, k), t, Voc, T, ("Vterm", "ia", "wm"))
        scale = np.ptp(clean["wm"])
        assert scale > 1.0
        assert np.max(np.abs(other["wm"] - clean["wm"])) < 1e-9 * np.max(np.abs(clean["wm"]))
        assert np.max(np.abs(other["Vterm"] - clean["Vterm"])) < 1e-9 * np.max(np.abs(clean["Vterm"]))
        np.testing.assert_allclose(other["ia"], clean["ia"] / k, rtol=1e-9, atol=1e-9)   # only ia sees k


def _starts(p, params):
    """Two different starts: the study's (x1.3, /1.3 alternately) and every parameter 30 % low."""
    v = {**p.battery.to_mapping(), **p.drivetrain.to_mapping()}
    return {"alternating": start_parameters(p, params, 1.3), "low": p.replace(**{n: 0.7 * v[n] for n in params})}


@pytest.mark.pipeline          # slow lane: two 8-parameter fits, ~10 s
@pytest.mark.filterwarnings("ignore::model.ParameterWarning")
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_symmetry_flagged_from_two_starts_and_seeds(rig, seed):
    p, t, Voc, T, clean = rig
    wm = clean["wm"] + NOISE_WM * np.random.default_rng(seed).standard_normal(t.size)
    # the six, Kv estimated separately from Kt (the reviewer's setting) and Jeq; Beq from the config (from wm alone
    # it trades with Kv through the steady state, a second undetermined direction that blurs the invariants below)
    params = (*SIX, "Kv", "Jeq")
    ends = {}
    for name, p0 in _starts(p, params).items():
        pf = ident.fit_powertrain(p0, t, Voc, T, {"wm": wm}, params)
        tab = pf.fit.table().set_index("parameter")
        flagged = [n for n in SIX if not tab.loc[n, "identifiable"]]
        assert flagged == list(SIX), (name, tab[["estimate", "ci_low", "ci_high", "reason"]])
        assert tab.loc[list(SIX), "ci_low"].isna().all()
        # each names partners along the symmetry (which of them clear the correlation threshold varies with the
        # noise seed and the LAPACK kernel: Rth named Cth, La, Kt, Kv but not Rs, Ra on one CPU)
        assert all(set(SIX) - {n} & set(tab.loc[n, "reason"].replace(",", " ").split()) for n in SIX), tab["reason"]
        ends[name] = pf.fit
    a, b = ends["alternating"], ends["low"]
    # the two starts end at different points along the symmetry (Cth apart by > 10 %) ...
    assert abs(np.log(a["Cth"] / b["Cth"])) > 0.1


@pytest.mark.filterwarnings("ignore::model.ParameterWarning")
def test_multistart_flags_the_symmetry_and_records_both_ends(rig):
    p, t, Voc, T, clean = rig
    wm = clean["wm"] + NOISE_WM * np.random.default_rng(3).standard_normal(t.size)
    params = ("Rs", "Rth", "Cth", "Ra", "La", "Kt", "Jeq")             # Kv, Beq from the config: only the k-scaling
    p0 = start_parameters(p, params, 1.3)
    pf = ident.fit_powertrain(p0, t, Voc, T, {"wm": wm}, params, starts=2)
    assert pf.start_estimates.shape == (2, len(params)) and pf.start_costs.shape == (2,)
    tab = pf.fit.table().set_index("parameter")
    assert not tab.loc[list(SIX), "identifiable"].any()
    # both ends fit equally well (the cost differs by far less than one noise variance) and differ along
    # the symmetry: Cth Kt is the same at both
    s2 = pf.start_costs[pf.best_start] / pf.fit.dof
    assert abs(pf.start_costs[0] - pf.start_costs[1]) < s2
    cth, kt = pf.start_estimates[:, 2], pf.start_estimates[:, 5]
    assert abs(np.log(cth[0] / cth[1])) > 0.1
    assert cth[0] * kt[0] == pytest.approx(cth[1] * kt[1], rel=0.02)


@pytest.mark.parametrize("seed", [0, 1])
def test_a_well_determined_case_keeps_its_intervals(rig, seed):
    # ia breaks the symmetry: from ia and wm, with Rs, Rth, Cth, Beq from the config, Ra, La, Kt, Kv, Jeq are
    # determined; reported identifiable, with 99.9 % intervals that hold the truth (10 intervals at 99.9 %: the
    # chance that a correct method misses one is 1 %; these seeds are fixed); two starts, no false multi-start flag
    p, t, Voc, T, clean = rig
    rng = np.random.default_rng(100 + seed)
    measured = {"ia": clean["ia"] + 0.5 * rng.standard_normal(t.size),
                "wm": clean["wm"] + NOISE_WM * rng.standard_normal(t.size)}
    params = ("Ra", "La", "Kt", "Kv", "Jeq")
    pf = ident.fit_powertrain(start_parameters(p, params, 1.3), t, Voc, T, measured, params, level=0.999, starts=2)
    tab = pf.fit.table().set_index("parameter")
    true = {**p.battery.to_mapping(), **p.drivetrain.to_mapping()}
    assert tab["identifiable"].all(), tab["reason"]
    for n in params:
        assert tab.loc[n, "ci_low"] <= true[n] <= tab.loc[n, "ci_high"], (n, tab.loc[n])
