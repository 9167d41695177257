"""Contract tests of model.core.parameters: loading, validation rules, error messages, replace().

Every invalid value must raise ``model.ParameterError`` (a ``ValueError``) whose message names the
dotted key, e.g. ``battery.Cth``.  Rules (model/parameters.py docstring): finite real numbers
only; Voc, Rth, Cth, Qnom_Ah, La, Kt, Kv, Jeq > 0; Rs, Ra, Beq >= 0; SOC in [0, 1].
"""

from __future__ import annotations

import copy
import dataclasses
import math

import numpy as np
import pytest
import yaml

import model
from studies.settings import load_parameters

SECTIONS = {
    "battery": ("Voc", "Rs", "Rth", "Cth", "Qnom_Ah"),
    "drivetrain": ("Ra", "La", "Kt", "Kv", "Jeq", "Beq"),
    "initial_state": ("Vc", "ia", "wm", "SOC"),
}
ALL_KEYS = [(s, k) for s, ks in SECTIONS.items() for k in ks]
POSITIVE = [("battery", k) for k in ("Voc", "Rth", "Cth", "Qnom_Ah")] + \
           [("drivetrain", k) for k in ("La", "Kt", "Kv", "Jeq")]
NON_NEGATIVE = [("battery", "Rs"), ("drivetrain", "Ra"), ("drivetrain", "Beq")]

# The paper's Section 5.3 script (Figure 2), in SI units.
PAPER = {
    "battery": {"Voc": 400.0, "Rs": 0.04, "Rth": 0.02, "Cth": 10000.0, "Qnom_Ah": 100.0},
    "drivetrain": {"Ra": 0.05, "La": 0.001, "Kt": 1.0, "Kv": 1.0, "Jeq": 1.5, "Beq": 0.01},
    "initial_state": {"Vc": 400.0, "ia": 0.0, "wm": 0.0, "SOC": 1.0},
}


def _mapping(paper_config) -> dict:
    return {k: copy.deepcopy(paper_config[k]) for k in SECTIONS}


def _raises(mapping, key: str) -> model.ParameterError:
    with pytest.raises(model.ParameterError) as exc:
        model.Parameters.from_mapping(mapping)
    err = exc.value
    assert err.key == key
    assert key in str(err)
    return err


# ---------------------------------------------------------------------------------- loading
def test_paper_yaml_holds_the_papers_section_5_3_values(paper_params):
    assert paper_params.to_mapping() == PAPER
    assert paper_params.battery.Qnom == 100 * 3600 == 360000.0
    assert paper_params.initial_state.Vc == paper_params.battery.Voc  # "Vc0 = Voc; start fully charged"


def test_every_value_is_a_float(paper_params):
    for section in SECTIONS:
        for name, value in getattr(paper_params, section).to_mapping().items():
            assert type(value) is float, (section, name)


def test_units_cover_every_parameter_and_state():
    for _, key in ALL_KEYS:
        assert key in model.UNITS
    assert model.UNITS["Cth"] == "F" and model.UNITS["Qnom"] == "C" and model.UNITS["Qnom_Ah"] == "Ah"


def test_from_config_ignores_study_settings(paper_config, paper_params):
    assert "studies" in paper_config and "results" in paper_config
    assert model.Parameters.from_config(paper_config) == paper_params


def test_round_trip_through_mapping(paper_params):
    assert model.Parameters.from_mapping(paper_params.to_mapping()) == paper_params


def test_parameters_are_immutable(paper_params):
    with pytest.raises(dataclasses.FrozenInstanceError):
        paper_params.battery.Cth = 1.0  # type: ignore[misc]


def test_integers_and_numpy_floats_are_accepted(paper_config):
    m = _mapping(paper_config)
    m["battery"]["Voc"] = 400
    m["drivetrain"]["Jeq"] = np.float64(1.5)
    p = model.Parameters.from_mapping(m)
    assert p.battery.Voc == 400.0 and type(p.battery.Voc) is float
    assert p.drivetrain.Jeq == 1.5


def test_parameter_error_is_a_value_error():
    assert issubclass(model.ParameterError, ValueError)


# ------------------------------------------------------------------------- invalid values
@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf], ids=["nan", "inf", "-inf"])
@pytest.mark.parametrize("section,key", ALL_KEYS, ids=[f"{s}.{k}" for s, k in ALL_KEYS])
def test_non_finite_values_are_rejected(paper_config, section, key, value):
    m = _mapping(paper_config)
    m[section][key] = value
    err = _raises(m, f"{section}.{key}")
    assert "finite" in err.rule


@pytest.mark.parametrize("value", [0.0, -1.0, -1e-12])
@pytest.mark.parametrize("section,key", POSITIVE, ids=[f"{s}.{k}" for s, k in POSITIVE])
def test_non_positive_values_are_rejected(paper_config, section, key, value):
    m = _mapping(paper_config)
    m[section][key] = value
    err = _raises(m, f"{section}.{key}")
    assert err.rule == "must be > 0"


@pytest.mark.parametrize("section,key", NON_NEGATIVE, ids=[f"{s}.{k}" for s, k in NON_NEGATIVE])
def test_negative_losses_are_rejected(paper_config, section, key):
    m = _mapping(paper_config)
    m[section][key] = -1e-3
    err = _raises(m, f"{section}.{key}")
    assert err.rule == "must be >= 0"


@pytest.mark.parametrize("zeros", [("Rs",), ("Ra",), ("Beq",), ("Rs", "Ra", "Beq")])
def test_zero_losses_are_allowed_and_the_model_stays_finite(paper_params, zeros):
    p = paper_params.replace(**{k: 0.0 for k in zeros})
    for f in model.FORMULATIONS:
        A, B = model.unified_matrices(p, f)
        assert np.all(np.isfinite(A)) and np.all(np.isfinite(B))
        poles = np.linalg.eigvals(A)
        assert np.all(np.isfinite(poles))
        assert np.all(poles.real <= 1e-12)  # still no unstable mode (a passive circuit)
        sys = model.unified(p, f)
        x_eq, drift = model.equilibrium(sys, np.array([400.0, 50.0]))
        assert np.all(np.isfinite(x_eq)) and np.isfinite(drift["SOC"])
        assert np.isfinite(model.dc_gain(sys, "Voc", "wm"))
    assert np.all(np.isfinite(np.asarray(model.drivetrain_only(p).A)))


@pytest.mark.parametrize("value", ["400", True, False, None, [400.0], {"value": 400.0}],
                         ids=["str", "True", "False", "None", "list", "dict"])
@pytest.mark.parametrize("section,key", [("battery", "Voc"), ("battery", "Cth"), ("drivetrain", "Beq"),
                                         ("initial_state", "SOC")])
def test_wrong_types_are_rejected(paper_config, section, key, value):
    m = _mapping(paper_config)
    m[section][key] = value
    err = _raises(m, f"{section}.{key}")
    assert "real number" in err.rule and type(value).__name__ in err.rule


@pytest.mark.parametrize("section,key", ALL_KEYS, ids=[f"{s}.{k}" for s, k in ALL_KEYS])
def test_missing_keys_are_named(paper_config, section, key):
    m = _mapping(paper_config)
    del m[section][key]
    err = _raises(m, f"{section}.{key}")
    assert "missing" in err.rule


@pytest.mark.parametrize("section", list(SECTIONS))
def test_missing_sections_are_named(paper_config, section):
    m = _mapping(paper_config)
    del m[section]
    err = _raises(m, section)
    assert "missing" in err.rule


@pytest.mark.parametrize("section,wrong,right", [
    ("battery", "Cht", "Cth"), ("battery", "Voc_V", "Voc"), ("battery", "Qnom", "Qnom_Ah"),
    ("drivetrain", "Jeg", "Jeq"), ("drivetrain", "Ra_", "Ra"),
    ("initial_state", "SOC0", "SOC"), ("initial_state", "Vc0", "Vc"),  # the paper's MATLAB names
])
def test_misspelt_keys_get_a_did_you_mean(paper_config, section, wrong, right):
    m = _mapping(paper_config)
    m[section][wrong] = m[section].pop(right)
    err = _raises(m, f"{section}.{wrong}")
    assert "unknown key" in err.rule
    assert f"did you mean '{right}'" in str(err)


def test_unknown_key_without_a_close_match_lists_the_allowed_keys(paper_config):
    m = _mapping(paper_config)
    m["battery"]["temperature_K"] = 298.15
    err = _raises(m, "battery.temperature_K")
    assert "Cth" in err.rule and "did you mean" not in err.rule
    # matching is case-sensitive: 'soc' gets the list of allowed keys, which contains 'SOC'
    m = _mapping(paper_config)
    m["initial_state"]["soc"] = m["initial_state"].pop("SOC")
    err = _raises(m, "initial_state.soc")
    assert "'SOC'" in err.rule


@pytest.mark.parametrize("wrong,right", [("batery", "battery"), ("drivetrian", "drivetrain"),
                                         ("initial", "initial_state")])
def test_misspelt_section_gets_a_did_you_mean(paper_config, wrong, right):
    m = _mapping(paper_config)
    m[wrong] = m.pop(right)
    err = _raises(m, wrong)
    assert f"did you mean '{right}'" in str(err)


def test_misspelt_section_in_a_config_file_gets_a_did_you_mean(paper_config, tmp_path):
    paper_config["batery"] = paper_config.pop("battery")
    path = tmp_path / "pack.yaml"
    path.write_text(yaml.safe_dump(paper_config))
    with pytest.raises(model.ParameterError) as exc:
        load_parameters(path)
    assert "did you mean 'battery'" in str(exc.value)


@pytest.mark.parametrize("section", list(SECTIONS))
@pytest.mark.parametrize("value", [None, 400.0, [1, 2]], ids=["None", "float", "list"])
def test_a_section_that_is_not_a_mapping_is_rejected(paper_config, section, value):
    m = _mapping(paper_config)
    m[section] = value
    _raises(m, section)


def test_top_level_must_be_a_mapping(tmp_path):
    with pytest.raises(model.ParameterError):
        model.Parameters.from_mapping([1, 2, 3])
    path = tmp_path / "list.yaml"
    path.write_text("- 1\n- 2\n")
    with pytest.raises(model.ParameterError) as exc:
        load_parameters(path)
    assert str(path) in str(exc.value)


@pytest.mark.parametrize("value", [-0.01, 1.01, -1e-9, 1 + 1e-9])
def test_soc_outside_the_unit_interval_is_rejected(paper_config, value):
    m = _mapping(paper_config)
    m["initial_state"]["SOC"] = value
    err = _raises(m, "initial_state.SOC")
    assert "[0, 1]" in err.rule


@pytest.mark.parametrize("value", [0.0, 0.5, 1.0])
def test_soc_on_the_unit_interval_is_accepted(paper_config, value):
    m = _mapping(paper_config)
    m["initial_state"]["SOC"] = value
    assert model.Parameters.from_mapping(m).initial_state.SOC == value


@pytest.mark.parametrize("key,value", [("Vc", -5.0), ("ia", -300.0), ("wm", -1000.0), ("Vc", 0.0)])
def test_initial_state_values_may_be_any_finite_number(paper_config, key, value):
    m = _mapping(paper_config)
    m["initial_state"][key] = value
    assert getattr(model.Parameters.from_mapping(m).initial_state, key) == value


# ------------------------------------------------------------------------------- replace()
def test_replace_changes_only_the_named_values(paper_params):
    q = paper_params.replace(Cth=5000.0, Rs=0.0, Beq=0.02, SOC=0.5)
    assert (q.battery.Cth, q.battery.Rs, q.drivetrain.Beq, q.initial_state.SOC) == (5000.0, 0.0, 0.02, 0.5)
    assert paper_params.battery.Cth == 10000.0  # the original is untouched
    changed = {"Cth", "Rs", "Beq", "SOC"}
    for section in SECTIONS:
        for k, v in getattr(q, section).to_mapping().items():
            if k not in changed:
                assert v == PAPER[section][k]
    assert paper_params.replace() == paper_params


@pytest.mark.parametrize("name,value,key", [
    ("Cth", 0.0, "battery.Cth"), ("La", -1e-3, "drivetrain.La"), ("Rs", -0.1, "battery.Rs"),
    ("Voc", math.nan, "battery.Voc"), ("Kt", "1.0", "drivetrain.Kt"), ("Jeq", True, "drivetrain.Jeq"),
    ("SOC", 2.0, "initial_state.SOC"), ("wm", math.inf, "initial_state.wm"),
])
def test_replace_validates(paper_params, name, value, key):
    with pytest.raises(model.ParameterError) as exc:
        paper_params.replace(**{name: value})
    assert exc.value.key == key and key in str(exc.value)


@pytest.mark.parametrize("wrong,right", [("Cht", "Cth"), ("Qnom", "Qnom_Ah"), ("Kvv", "Kv")])
def test_replace_unknown_name_suggests(paper_params, wrong, right):
    with pytest.raises(model.ParameterError) as exc:
        paper_params.replace(**{wrong: 1.0})
    assert exc.value.key == wrong
    assert f"did you mean '{right}'" in str(exc.value)


def test_kt_not_kv_warns_and_is_named(paper_params):
    """Kt != Kv is valid but unphysical: building the model warns, and the sentence names both values."""
    assert paper_params.physical_warnings() == []
    q = paper_params.replace(Kt=1.2)
    (msg,) = q.physical_warnings()
    assert "Kt = 1.2" in msg and "Kv = 1.0" in msg and "creates" in msg
    with pytest.warns(model.ParameterWarning, match="Kt = 1.2"):
        model.drivetrain(q)
    assert "destroys" in paper_params.replace(Kv=1.3).physical_warnings()[0]


def test_the_papers_defaults_agree_with_config_paper_yaml(paper_config):
    """model.core.parameters.PAPER (the sweeps' defaults) and config/paper.yaml hold the same values."""
    assert model.Parameters.paper().to_mapping() == model.Parameters.from_config(paper_config).to_mapping()
