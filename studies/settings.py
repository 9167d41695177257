"""Validation of a whole pipeline config, run by the Snakefile before any job starts.

Three layers, each naming the key, the value and the rule:
1. :class:`model.Parameters` (the physical rules of the parameters, with "did you mean");
2. the JSON schema ``config/schema.yaml`` (types, required and unknown keys, signs), which also
   fills the schema's defaults: the one schema validation of a run;
3. the cross-field rules below (a step inside its horizon, a grid that increases, a sample
   budget), which a schema cannot express.
"""

from __future__ import annotations

import difflib
import math
from pathlib import Path

import model

SCHEMA = Path(__file__).resolve().parent.parent / "config" / "schema.yaml"
#: Upper bound on samples per simulation: keeps a typo in dt from filling the disk.
MAX_SAMPLES = 2_000_000
#: Log time stamps are integer nanoseconds (MCAP, Rerun): a step must be at least 1 ns and the
#: horizon must fit in a signed 64-bit count of them.
MIN_DT_S = 1e-9
MAX_HORIZON_S = 9.0e9


class ConfigError(ValueError):
    def __init__(self, key: str, value, rule: str):
        self.key, self.value, self.rule = key, value, rule
        super().__init__(f"{key} = {value!r}: {rule}")


def _schema_error(err) -> ConfigError:
    key = ".".join(str(k) for k in err.absolute_path) or "(top level)"
    if err.validator == "additionalProperties":
        import re

        extra = re.findall(r"'([^']+)' was unexpected", err.message)
        allowed = list(err.schema.get("properties", {}))
        if extra:
            close = difflib.get_close_matches(extra[0], allowed, n=1)
            hint = f"; did you mean '{close[0]}'?" if close else f"; allowed keys: {allowed}"
            name = f"{key}.{extra[0]}" if key != "(top level)" else extra[0]
            return ConfigError(name, err.instance[extra[0]], "unknown key" + hint)
    if err.validator == "required":
        import re

        missing = re.findall(r"'([^']+)' is a required property", err.message)
        name = f"{key}.{missing[0]}" if missing and key != "(top level)" else (missing[0] if missing else key)
        return ConfigError(name, None, "missing required key")
    hint = model.parameters.yaml_number_hint(err.instance) if err.validator == "type" else ""
    return ConfigError(key, err.instance, err.message + hint)


def _fill_defaults(schema: dict, config: dict) -> None:
    """Set every ``default`` of the schema that ``config`` leaves out (in place), as Snakemake's
    ``validate(..., set_default=True)`` would; run on a config already known to be valid."""
    import jsonschema

    base = jsonschema.Draft202012Validator
    properties = base.VALIDATORS["properties"]

    def set_defaults(validator, props, instance, subschema):
        if isinstance(instance, dict):
            for key, sub in props.items():
                if isinstance(sub, dict) and "default" in sub:
                    instance.setdefault(key, sub["default"])
        yield from properties(validator, props, instance, subschema)

    filler = jsonschema.validators.extend(base, {"properties": set_defaults})
    for _ in filler(schema).iter_errors(config):
        pass


def validate_schema(config: dict) -> None:
    """Validate ``config`` against ``config/schema.yaml`` and fill the schema's defaults (in place).

    The one schema validation of a run: the Snakefile does not call Snakemake's ``validate`` again.
    """
    import jsonschema
    import yaml

    schema = yaml.safe_load(SCHEMA.read_text())
    validator = jsonschema.Draft202012Validator(schema)
    errors = sorted(validator.iter_errors(config), key=lambda e: (len(list(e.absolute_path)), str(list(e.absolute_path))))
    if errors:
        raise _schema_error(errors[0])
    _fill_defaults(schema, config)


def _numbers(node, path: str):
    """Every number in a nested settings mapping, with its dotted key (``[i]`` for list items)."""
    if isinstance(node, dict):
        for k, v in node.items():
            yield from _numbers(v, f"{path}.{k}")
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield from _numbers(v, f"{path}[{i}]")
    elif isinstance(node, (int, float)) and not isinstance(node, bool):
        yield path, float(node)


def load_parameters(path) -> model.Parameters:
    """Read a YAML parameter file (or a whole pipeline config) and validate its parameters.

    File reading lives here, not in ``model/`` (which is equations and numerics only).  A file
    that is not a YAML mapping raises :class:`model.ParameterError` naming the file.
    """
    import yaml

    with open(path) as f:
        data = yaml.safe_load(f)
    if not isinstance(data, dict):
        raise model.ParameterError(str(path), data, "must be a YAML mapping")
    return model.Parameters.from_config(data)


def check_config(config: dict) -> model.Parameters:
    """Raise :class:`ConfigError` or :class:`model.ParameterError` on the first broken rule; on a
    valid config, fill the schema's defaults (in place) and return the parameters."""
    # physical rules first: their messages are the most specific ("did you mean", units)
    p = model.Parameters.from_config(config)
    validate_schema(config)
    for key, value in _numbers(config.get("studies", {}), "studies"):
        if not math.isfinite(value):
            raise ConfigError(key, value, "must be finite (not NaN or inf)")
    s = config["studies"]
    step = s["step_load"]
    for horizon_key in ("horizon_s", "soc_horizon_s"):
        if not step["t_step_s"] < step[horizon_key]:
            raise ConfigError("studies.step_load.t_step_s", step["t_step_s"],
                              f"the load step must happen inside the horizon (< studies.step_load.{horizon_key} = {step[horizon_key]})")
    for name, h_key, dt_key in (("step_load", "horizon_s", "dt_s"), ("step_load", "soc_horizon_s", "soc_dt_s"),
                                ("startup", "horizon_s", "dt_s")):
        h, dt = s[name][h_key], s[name][dt_key]
        if dt > h:
            raise ConfigError(f"studies.{name}.{dt_key}", dt, f"must not exceed studies.{name}.{h_key} = {h} s")
        if dt < MIN_DT_S:
            raise ConfigError(f"studies.{name}.{dt_key}", dt, f"must be >= {MIN_DT_S:g} s (the logs time-stamp in integer ns)")
        if h > MAX_HORIZON_S:
            raise ConfigError(f"studies.{name}.{h_key}", h, f"must be <= {MAX_HORIZON_S:g} s (int64 nanosecond time stamps)")
        if h / dt > MAX_SAMPLES:
            raise ConfigError(f"studies.{name}.{dt_key}", dt, f"gives {h / dt:.3g} samples; at most {MAX_SAMPLES} allowed")
    if not step["dt_s"] < step["t_step_s"]:
        raise ConfigError("studies.step_load.dt_s", step["dt_s"], "must be smaller than t_step_s so the pre-step state is sampled")
    b = s["bode"]
    if not b["omega_min_rad_s"] < b["omega_max_rad_s"]:
        raise ConfigError("studies.bode.omega_max_rad_s", b["omega_max_rad_s"],
                          f"the frequency grid must increase (> omega_min_rad_s = {b['omega_min_rad_s']})")
    for key, (symbol, _unit) in {"Cth_F": ("Cth", "F"), "Rth_Ohm": ("Rth", "Ohm"), "Rs_Ohm": ("Rs", "Ohm")}.items():
        values = s["pole_migration"][key]
        for i, v in enumerate(values):
            try:
                p.replace(**{symbol: v})
            except model.ParameterError as e:
                raise ConfigError(f"studies.pole_migration.{key}[{i}]", v, e.rule) from None
        if len(set(values)) != len(values):
            raise ConfigError(f"studies.pole_migration.{key}", values, "values must be distinct")
    return p
