#!/usr/bin/env python
"""Import FASTSim's own vehicles, drive cycles and results into the project.

    pip install -c constraints.txt -e ".[fastsim]"
    python tools/import_fastsim.py            # rewrite the files below from FASTSim 3.1.0
    python tools/import_fastsim.py --check    # regenerate in memory and compare with the committed files
    python tools/import_fastsim.py --out DIR  # write under DIR instead of the repository
    python tools/import_fastsim.py --table tables/fastsim_live.csv
                                              # FASTSim run now beside the committed reference values
                                              # (the pipeline's rule fastsim_live, when the extra is installed)

Writes
- ``config/vehicles/bolt.yaml``, ``config/vehicles/model3.yaml``: the ``vehicle:`` section
  (:class:`model.vehicle.Vehicle`) from ``fastsim.Vehicle.from_resource(...).to_dict()``, a
  ``pack:`` block, the DC-equivalent ``motor:`` block (:func:`model.vehicle.dc_motor`) and a
  ``source:`` block naming FASTSim's version, the resource and the dict path of every value;
- ``data/cycles/udds.csv``, ``data/cycles/hwfet.csv`` (``t_s, v_m_s``) from
  ``fastsim.Cycle.from_resource(...)``; their provenance is ``data/cycles/README.md``;
- ``tests/reference/fastsim_reference.csv``: FASTSim's own ``SimDrive`` on its own vehicle files,
  both vehicles on both cycles, one row per quantity (``QUANTITIES`` below says how each is read
  from ``sd.to_dataframe()``).

This is the only code of the project that imports ``fastsim``; the pipeline reads the files.
Before writing, it checks that :func:`model.vehicle.wheel_power_fastsim` reproduces FASTSim's
per-step tractive power on every run (the conventions the files rely on).
"""

from __future__ import annotations

import argparse
import io
import math
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

from studies.fastsim_live import VERSION as FASTSIM_VERSION  # noqa: E402  (3.1.0: the extra pins it)
MPH = 0.44704   # m/s per mph (exact)

#: Values FASTSim's BEV files do not have, from public data (each with its source).
VEHICLES = {
    "bolt": {
        "resource": "2020 Chevrolet Bolt EV thrml.yaml",
        "gear_ratio": (7.05, "final drive ratio 7.05:1 (GM's Bolt EV powertrain release, 2016; the same drive unit "
                             "through 2021)"),
        "motor_inertia": (0.05, "estimate, not published: a solid steel rotor of ~0.15 m diameter and ~0.12 m "
                                "length, 0.5 m r^2 = 0.05 kg m^2; it is 1.4 % of Jeq"),
        "V_nominal": (350.0, "GM: 96 cell groups in series (288 cells, 96s3p) at ~3.65 V per NMC cell"),
        "v_top": (91.0 * MPH, "published top speed 91 mph (146 km/h)"),
        "T_max": (360.0, "GM: 360 N m (266 lb ft) peak motor torque"),
        "published_power": "FASTSim's value; GM publishes 150 kW",
    },
    "model3": {
        "resource": "2022 Tesla Model 3 RWD thrml.yaml",
        "gear_ratio": (9.04, "gearbox reduction 9.04:1, the commonly published Model 3 single-speed ratio "
                             "(Tesla's owner's manual, China edition, lists 9.03:1: 0.2 % on Jeq)"),
        "motor_inertia": (0.05, "estimate, not published (as for the Bolt); it is 2.0 % of Jeq"),
        "V_nominal": (320.0, "the voltage of the motor table in Tesla's Model 3 owner's manual (China edition, "
                             "motors 3D3/3D7: 320 V), taken as the pack's nominal voltage"),
        "v_top": (140.0 * MPH, "published top speed 140 mph (225 km/h)"),
        "T_max": (340.0, "Tesla's owner's manual (China edition), rear motor 3D7: 340 N m"),
        "published_power": "FASTSim's value, used with its efficiency map so the motor is the one FASTSim "
                           "simulates; the owner's manual lists 194 kW for the 3D7",
    },
}
#: the paper's armature time constant La / Ra = 0.001 H / 0.05 Ohm, carried over (model.vehicle.dc_motor)
TAU_A = 0.02
CYCLES = {"udds": "udds.csv", "hwfet": "hwfet.csv"}

#: (quantity, unit, definition on sd.to_dataframe(); ``dt`` is t_i - t_{i-1}, 0 on row 0, the
#: rectangle rule FASTSim accumulates its energies with; H = "veh.history.", R = the battery's
#: "veh.pt_type.BEV.res.history.", M = the motor's "veh.pt_type.BEV.em.history.", X = the
#: transmission's "veh.pt_type.BEV.transmission.history.")
QUANTITIES = [
    ("distance", "m", "H dist_meters[-1]"),
    ("tractive_energy_positive", "J", "sum max(H pwr_tractive_watts, 0) dt: positive wheel (tractive) energy"),
    ("tractive_energy_negative", "J", "sum min(H pwr_tractive_watts, 0) dt: braking demand at the wheels (<= 0)"),
    ("tractive_energy_net", "J", "H energy_tractive_joules[-1]"),
    ("drag_energy", "J", "H energy_drag_joules[-1]"),
    ("rolling_energy", "J", "H energy_rr_joules[-1]"),
    ("ascent_energy", "J", "H energy_ascent_joules[-1]"),
    ("accel_energy_positive", "J", "sum max(H pwr_accel_watts, 0) dt"),
    ("wheel_inertia_energy_positive", "J", "sum max(H pwr_whl_inertia_watts, 0) dt"),
    ("friction_brake_energy", "J", "H energy_brake_joules[-1]"),
    ("aux_energy", "J", "H energy_aux_joules[-1]: the 250 W auxiliary load"),
    ("transmission_loss_energy", "J", "X energy_loss_joules[-1]"),
    ("motor_loss_energy", "J", "M energy_loss_joules[-1]"),
    ("regenerated_energy_shaft", "J", "-sum min(M pwr_mech_prop_out_watts, 0) dt: mechanical energy into the motor "
                                      "while braking"),
    ("regenerated_energy", "J", "-sum min(M pwr_elec_prop_in_watts, 0) dt: electrical energy out of the motor while "
                                "braking"),
    ("battery_energy_out", "J", "sum max(R pwr_out_electrical_watts, 0) dt: out of the terminals (discharge)"),
    ("battery_energy_in", "J", "-sum min(R pwr_out_electrical_watts, 0) dt: into the terminals (charge)"),
    ("battery_energy_net", "J", "R energy_out_electrical_joules[-1]: net at the terminals"),
    ("battery_energy_per_km", "Wh/km", "R energy_out_electrical_joules[-1] / 3600 / (H dist_meters[-1] / 1000)"),
    ("battery_chemical_energy_net", "J", "R energy_out_chemical_joules[-1]: terminals plus internal loss"),
    ("battery_loss_energy", "J", "R energy_loss_joules[-1]"),
    ("soc_initial", "1", "R soc[0] (FASTSim starts at the pack's max_soc)"),
    ("soc_final", "1", "R soc[-1]"),
]
PREFIX = {"H": "veh.history.", "R": "veh.pt_type.BEV.res.history.", "M": "veh.pt_type.BEV.em.history.",
          "X": "veh.pt_type.BEV.transmission.history."}
REFERENCE_COLUMNS = ["vehicle", "cycle", "quantity", "unit", "value", "fastsim_version", "definition"]


def _fastsim():
    try:
        import fastsim
    except ImportError as e:
        raise SystemExit(f"tools/import_fastsim.py needs FASTSim {FASTSIM_VERSION}, which is not installed ({e}).\n"
                         "Install the optional extra: pip install -c constraints.txt -e \".[fastsim]\"") from None
    version = getattr(fastsim, "__version__", "?")
    if version != FASTSIM_VERSION:
        raise SystemExit(f"tools/import_fastsim.py: FASTSim {version} is installed; the committed files come from "
                         f"FASTSim {FASTSIM_VERSION}: pip install fastsim=={FASTSIM_VERSION}")
    return fastsim


def _num(x) -> str:
    """A float as YAML 1.1 reads it back exactly (PyYAML needs a '.' and a signed exponent)."""
    if isinstance(x, int) and not isinstance(x, bool):
        return str(x)
    s = repr(float(x))
    if "e" in s:
        mant, exp = s.split("e")
        mant = mant if "." in mant else mant + ".0"
        exp = exp if exp[0] in "+-" else "+" + exp
        s = f"{mant}e{exp}"
    return s


def _get(d: dict, path: str):
    for k in path.split("."):
        d = d[k]
    return d


# ---- vehicles ---------------------------------------------------------------------------------
#: vehicle field <- path in fastsim.Vehicle.to_dict()
VEHICLE_PATHS = {
    "mass": "mass_kilograms",
    "wheel_radius": "chassis.wheel_radius_meters",
    "num_wheels": "chassis.num_wheels",
    "wheel_inertia": "chassis.wheel_inertia_kilogram_square_meters",
    "transmission_efficiency": "pt_type.BEV.transmission.eff_interp",
    "drag_coef": "chassis.drag_coef",
    "frontal_area": "chassis.frontal_area_square_meters",
    "rr_coef": "chassis.wheel_rr_coef",
}
PACK_PATHS = {
    "energy_capacity": ("pt_type.BEV.res.energy_capacity_joules", "J"),
    "P_out_max": ("pt_type.BEV.res.pwr_out_max_watts", "W"),
    "min_soc": ("pt_type.BEV.res.min_soc", "1"),
    "max_soc": ("pt_type.BEV.res.max_soc", "1"),
    "P_aux": ("pwr_aux_base_watts", "W"),
}
EM_POWER = "pt_type.BEV.em.pwr_out_max_watts"
EM_EFF = "pt_type.BEV.em.eff_interp_achieved.data.values.data[-1]"
GRAVITY = 9.8   # FASTSim's uc::ACC_GRAV, checked on every run's rolling-resistance history (check_conventions)


def vehicle_data(fastsim, key: str) -> dict:
    """The vehicle's values: ``vehicle`` (the config section), ``pack``, ``rating`` and their sources."""
    spec = VEHICLES[key]
    d = fastsim.Vehicle.from_resource(spec["resource"]).to_dict()
    veh = {k: _get(d, p) for k, p in VEHICLE_PATHS.items()}
    if not isinstance(veh["transmission_efficiency"], (int, float)):
        raise SystemExit(f"{spec['resource']}: {VEHICLE_PATHS['transmission_efficiency']} is not a constant "
                         f"({veh['transmission_efficiency']!r}); the import takes a constant efficiency only")
    veh = {"mass": float(veh["mass"]), "wheel_radius": float(veh["wheel_radius"]), "num_wheels": int(veh["num_wheels"]),
           "wheel_inertia": float(veh["wheel_inertia"]), "gear_ratio": spec["gear_ratio"][0],
           "transmission_efficiency": float(veh["transmission_efficiency"]), "motor_inertia": spec["motor_inertia"][0],
           "drag_coef": float(veh["drag_coef"]), "frontal_area": float(veh["frontal_area"]),
           "rr_coef": float(veh["rr_coef"]), "air_density": float(fastsim.Air.get_density()),
           "gravity": GRAVITY, "grade": 0.0}
    pack = {k: float(_get(d, p)) for k, (p, _) in PACK_PATHS.items()}
    pack["V_nominal"] = spec["V_nominal"][0]
    em_eff = d["pt_type"]["BEV"]["em"]["eff_interp_achieved"]
    frac = em_eff["data"]["grid"][0]["data"]
    if frac[-1] != 1.0:
        raise SystemExit(f"{spec['resource']}: the motor efficiency grid does not end at full power ({frac[-1]})")
    rating = {"V_nominal": spec["V_nominal"][0], "v_top": spec["v_top"][0], "P_max": float(_get(d, EM_POWER)),
              "T_max": spec["T_max"][0], "efficiency_at_P_max": float(em_eff["data"]["values"]["data"][-1]),
              "tau_a": TAU_A}
    return {"name": d["name"], "vehicle": veh, "pack": pack, "rating": rating, "spec": spec}


def cycle_data(fastsim, key: str) -> dict:
    c = fastsim.Cycle.from_resource(CYCLES[key]).to_dict()
    t, v = [float(x) for x in c["time_seconds"]], [float(x) for x in c["speed_meters_per_second"]]
    if any(g != 0.0 for g in c["grade"]):
        raise SystemExit(f"{CYCLES[key]}: has a non-zero grade; the import writes level cycles only")
    return {"t": t, "v": v}


def vehicle_yaml(key: str, data: dict, cycles: dict) -> str:
    import model.vehicle as mv

    veh = mv.Vehicle.from_mapping(data["vehicle"])
    rating = mv.MotorRating.from_mapping(data["rating"])
    motor = mv.dc_motor(veh, rating)
    spec, v, p, r = data["spec"], data["vehicle"], data["pack"], data["rating"]
    peak = {c: max(cy["v"]) for c, cy in cycles.items()}
    margin = ", ".join(f"{c.upper()} peak {peak[c] * 3.6:.1f} km/h: x{r['v_top'] / peak[c]:.2f}" for c in cycles)
    s = veh.shaft(mv.kmh(50.0))
    out = io.StringIO()
    w = out.write
    w(f"# {data['name']}: road load and drive from FASTSim {FASTSIM_VERSION}'s own vehicle file, plus public data.\n")
    w("# Written by tools/import_fastsim.py (do not edit by hand: rerun it). SI units (model/vehicle/road.py).\n")
    w("# The pipeline reads this file; it never needs FASTSim.\n")
    w(f"name: {data['name']}\n\n")
    w("vehicle:                         # a config `vehicle:` section (model.vehicle.Vehicle.from_mapping)\n")
    units = mv.UNITS
    notes = {"gear_ratio": "public data, not in FASTSim (source.public)", "motor_inertia": "estimate (source.public)",
             "air_density": "FASTSim's own (fastsim.Air.get_density(): 22 C, 180 m), not the 1.2 its history shows",
             "gravity": "FASTSim's constant", "grade": "level road (UDDS and HWFET are level)"}
    for k, x in v.items():
        w(f"  {k + ':':24s} {_num(x):22s} # {units[k]}" + (f"  {notes[k]}" if k in notes else "") + "\n")
    w(f"\n# At 50 km/h (model.vehicle.Vehicle.shaft): wm0 = {s.wm0:.1f} rad/s, Jeq = {s.Jeq:.4g} kg m^2, "
      f"Beq = {s.Beq:.4g} N m s/rad,\n# T_load = {s.T_load:.4g} N m (T_0 = {s.T_0:.4g} N m); the paper: Jeq = 1.5, "
      "Beq = 0.01.\n\n")
    w("pack:                            # FASTSim's battery (source.paths), nominal voltage from public data\n")
    pu = {k: u for k, (_, u) in PACK_PATHS.items()}
    pu["V_nominal"] = "V"
    for k, x in p.items():
        w(f"  {k + ':':24s} {_num(x):22s} # {pu[k]}\n")
    w("\n# DC-equivalent motor (model.vehicle.dc_motor(vehicle, rating); docs/vehicle.md): Kt = Kv puts the no-load\n"
      "# speed at V_nominal at the published top speed, Ra books the motor's whole loss at P_max as copper loss at\n"
      "# peak torque, La = tau_a Ra. A proposal for the linear model, not a measured machine.\n"
      f"# No-load speed margin over the cycles' peaks: {margin}.\n")
    w("motor:\n  rating:\n")
    ru = {"V_nominal": "V", "v_top": "m/s", "P_max": "W", "T_max": "N m", "efficiency_at_P_max": "1", "tau_a": "s"}
    rn = {"V_nominal": spec["V_nominal"][1], "v_top": spec["v_top"][1], "P_max": f"{EM_POWER}: {spec['published_power']}",
          "T_max": spec["T_max"][1], "efficiency_at_P_max": f"FASTSim {EM_EFF} (at fraction 1.0 of P_max)",
          "tau_a": "the paper's La/Ra = 0.001/0.05 s, carried over"}
    for k, x in r.items():
        w(f"    {k + ':':22s} {_num(x):22s} # {ru[k]}  {rn[k]}\n")
    mu = {"Kt": "N m/A", "Kv": "V s/rad", "Ra": "Ohm", "La": "H", "I_max": "A  motor current at T_max (not the "
          "battery current)", "wm_no_load": "rad/s  at V_nominal", "wm_base": "rad/s  P_max / T_max"}
    for k, x in motor.items():
        w(f"  {k + ':':24s} {_num(x):22s} # {mu[k]}\n")
    w("\nsource:\n")
    w(f"  fastsim_version: {FASTSIM_VERSION}\n")
    w(f"  resource: \"{spec['resource']}\"   # fastsim.Vehicle.from_resource(...)\n")
    w("  paths:                         # key in this file: where its value comes from\n")
    for k, path in VEHICLE_PATHS.items():
        w(f"    vehicle.{k}: \"Vehicle.to_dict() {path}\"\n")
    w("    vehicle.air_density: \"fastsim.Air.get_density() (default 22 C, 180 m); equals the density in the drag "
      "history (checked)\"\n")
    w("    vehicle.gravity: \"FASTSim's constant 9.8 (checked on the rolling-resistance history)\"\n")
    for k, (path, _) in PACK_PATHS.items():
        w(f"    pack.{k}: \"Vehicle.to_dict() {path}\"\n")
    w(f"    motor.rating.P_max: \"Vehicle.to_dict() {EM_POWER}\"\n")
    w(f"    motor.rating.efficiency_at_P_max: \"Vehicle.to_dict() {EM_EFF}\"\n")
    w("  public:                        # values FASTSim's file does not have\n")
    for k in ("gear_ratio", "motor_inertia"):
        w(f"    vehicle.{k}: \"{spec[k][1]}\"\n")
    for k in ("V_nominal", "v_top", "T_max"):
        w(f"    motor.rating.{k}: \"{spec[k][1]}\"\n")
    text = out.getvalue()
    _check_roundtrip(text, data, motor)
    return text


def _check_roundtrip(text: str, data: dict, motor: dict) -> None:
    import yaml

    back = yaml.safe_load(text)
    assert back["vehicle"] == data["vehicle"], (back["vehicle"], data["vehicle"])
    assert back["pack"] == data["pack"] and back["motor"]["rating"] == data["rating"]
    assert {k: back["motor"][k] for k in motor} == motor


# ---- cycles ---------------------------------------------------------------------------------
def cycle_csv(cycle: dict) -> str:
    lines = ["t_s,v_m_s"] + [f"{_num(t)},{_num(v)}" for t, v in zip(cycle["t"], cycle["v"])]
    return "\n".join(lines) + "\n"


# ---- FASTSim's own results ----------------------------------------------------------------------
def run(fastsim, key: str, cycle: str):
    v = fastsim.Vehicle.from_resource(VEHICLES[key]["resource"])
    c = fastsim.Cycle.from_resource(CYCLES[cycle])
    sd = fastsim.SimDrive(v, c)
    sd.run()
    return sd.to_dataframe()


def quantities(df) -> dict[str, float]:
    """Every ``QUANTITIES`` value of one FASTSim run (its definitions, read from ``df``)."""
    import numpy as np

    col = lambda s: df[PREFIX[s[0]] + s[2:]].to_numpy(float)
    t = col("H time_seconds")
    dt = np.diff(t, prepend=t[0])
    pos = lambda s: float(np.sum(np.maximum(col(s), 0.0) * dt))
    neg = lambda s: float(np.sum(np.minimum(col(s), 0.0) * dt))
    last = lambda s: float(col(s)[-1])
    dist = last("H dist_meters")
    return {
        "distance": dist,
        "tractive_energy_positive": pos("H pwr_tractive_watts"),
        "tractive_energy_negative": neg("H pwr_tractive_watts"),
        "tractive_energy_net": last("H energy_tractive_joules"),
        "drag_energy": last("H energy_drag_joules"),
        "rolling_energy": last("H energy_rr_joules"),
        "ascent_energy": last("H energy_ascent_joules"),
        "accel_energy_positive": pos("H pwr_accel_watts"),
        "wheel_inertia_energy_positive": pos("H pwr_whl_inertia_watts"),
        "friction_brake_energy": last("H energy_brake_joules"),
        "aux_energy": last("H energy_aux_joules"),
        "transmission_loss_energy": last("X energy_loss_joules"),
        "motor_loss_energy": last("M energy_loss_joules"),
        "regenerated_energy_shaft": -neg("M pwr_mech_prop_out_watts"),
        "regenerated_energy": -neg("M pwr_elec_prop_in_watts"),
        "battery_energy_out": pos("R pwr_out_electrical_watts"),
        "battery_energy_in": -neg("R pwr_out_electrical_watts"),
        "battery_energy_net": last("R energy_out_electrical_joules"),
        "battery_energy_per_km": last("R energy_out_electrical_joules") / 3600.0 / (dist / 1000.0),
        "battery_chemical_energy_net": last("R energy_out_chemical_joules"),
        "battery_loss_energy": last("R energy_loss_joules"),
        "soc_initial": float(col("R soc")[0]),
        "soc_final": float(col("R soc")[-1]),
    }


def check_conventions(df, vehicle_section: dict) -> float:
    """Largest relative difference between FASTSim's per-step tractive power and
    :func:`model.vehicle.wheel_power_fastsim` on the same trace; fails above 1e-9.  Also checks the
    density and gravity the files carry against the drag and rolling-resistance histories."""
    import numpy as np
    import model.vehicle as mv

    veh = mv.Vehicle.from_mapping(vehicle_section)
    h = lambda k: df["veh.history." + k].to_numpy(float)
    t, v = h("time_seconds"), h("speed_ach_meters_per_second")
    if np.abs(v - df["cyc.speed_meters_per_second"].to_numpy(float)).max() != 0.0:
        raise SystemExit("FASTSim missed the trace: its achieved speed differs from the cycle's")
    P = mv.wheel_power_fastsim(veh, t, v)
    vbar = 0.5 * (v[1:] + v[:-1])
    moving = vbar > 0.1
    rho = h("pwr_drag_watts")[1:][moving] / (0.5 * veh.drag_coef * veh.frontal_area * vbar[moving] ** 3)
    g = h("pwr_rr_watts")[1:][moving] / (veh.mass * veh.rr_coef * vbar[moving])
    for name, got, want in (("air density", rho, veh.air_density), ("gravity", g, veh.gravity)):
        if np.abs(got / want - 1).max() > 1e-12:
            raise SystemExit(f"FASTSim's {name} is {np.median(got)!r}, the file says {want!r}")
    scale = np.abs(h("pwr_tractive_watts")).max()
    err = float(np.abs(P["total"] - h("pwr_tractive_watts")).max() / scale)
    if err > 1e-9:
        raise SystemExit(f"model.vehicle.wheel_power_fastsim differs from FASTSim's tractive power by {err:.3g}")
    return err


def reference_csv(rows: list[dict]) -> str:
    import csv

    out = io.StringIO()
    wr = csv.writer(out, lineterminator="\n")
    wr.writerow(REFERENCE_COLUMNS)
    for r in rows:
        wr.writerow([r["vehicle"], r["cycle"], r["quantity"], r["unit"], _num(r["value"]), FASTSIM_VERSION,
                     r["definition"]])
    return out.getvalue()


def build(verbose: bool = False, conventions: dict | None = None) -> dict[str, str]:
    """Every file this tool writes, ``{path relative to the repository: text}``; ``conventions``, if
    given, receives ``{(vehicle, cycle): max relative difference}`` of :func:`check_conventions`."""
    fastsim = _fastsim()
    cycles = {c: cycle_data(fastsim, c) for c in CYCLES}
    files: dict[str, str] = {}
    rows = []
    for key in VEHICLES:
        data = vehicle_data(fastsim, key)
        files[f"config/vehicles/{key}.yaml"] = vehicle_yaml(key, data, cycles)
        for c in CYCLES:
            df = run(fastsim, key, c)
            err = check_conventions(df, data["vehicle"])
            if conventions is not None:
                conventions[(key, c)] = err
            if verbose:
                print(f"{key} {c}: model.vehicle.wheel_power_fastsim vs FASTSim tractive power: max rel diff {err:.2e}")
            q = quantities(df)
            rows += [{"vehicle": key, "cycle": c, "quantity": n, "unit": u, "value": q[n], "definition": d}
                     for n, u, d in QUANTITIES]
    for c, cy in cycles.items():
        files[f"data/cycles/{c}.csv"] = cycle_csv(cy)
    files["tests/reference/fastsim_reference.csv"] = reference_csv(rows)
    return files


def compare(files: dict[str, str], root: Path, rtol: float = 1e-9) -> list[str]:
    """Differences between ``files`` and those under ``root``: text exactly, the reference values to ``rtol``."""
    import csv

    problems = []
    for rel, text in files.items():
        path = root / rel
        if not path.exists():
            problems.append(f"{rel}: missing")
            continue
        have = path.read_text()
        if rel.endswith("fastsim_reference.csv"):
            a, b = list(csv.DictReader(io.StringIO(text))), list(csv.DictReader(io.StringIO(have)))
            keyf = lambda r: (r["vehicle"], r["cycle"], r["quantity"])
            if [keyf(r) for r in a] != [keyf(r) for r in b]:
                problems.append(f"{rel}: rows differ")
                continue
            for x, y in zip(a, b):
                if not math.isclose(float(x["value"]), float(y["value"]), rel_tol=rtol, abs_tol=1e-12) \
                        or x["unit"] != y["unit"] or x["fastsim_version"] != y["fastsim_version"]:
                    problems.append(f"{rel}: {keyf(x)} FASTSim now {x['value']} {x['unit']}, committed "
                                    f"{y['value']} {y['unit']} (FASTSim {y['fastsim_version']})")
        elif have != text:
            problems.append(f"{rel}: differs from what FASTSim {FASTSIM_VERSION} gives now")
    return problems


#: columns of ``--table`` (the pipeline's ``tables/fastsim_live.csv``)
LIVE_COLUMNS = ["vehicle", "cycle", "quantity", "unit", "fastsim_live", "fastsim_committed", "rel_diff", "agrees",
                "fastsim_version_live", "fastsim_version_committed", "tractive_power_max_rel_diff"]


def live_table(root: Path = REPO, rtol: float = 1e-9):
    """FASTSim's ``SimDrive`` run now (both vehicles, both cycles) beside the committed reference
    values ``tests/reference/fastsim_reference.csv`` under ``root``: one row per quantity, the
    relative difference, whether it agrees to ``rtol`` (what ``--check`` requires), both versions,
    and the run's check of the road-load conventions (:func:`check_conventions`: the largest
    relative difference between FASTSim's tractive power and :func:`model.vehicle.wheel_power_fastsim`)."""
    import csv

    import pandas as pd

    conventions: dict = {}
    files = build(conventions=conventions)
    live = list(csv.DictReader(io.StringIO(files["tests/reference/fastsim_reference.csv"])))
    committed = {(r["vehicle"], r["cycle"], r["quantity"]): r
                 for r in csv.DictReader(io.StringIO((root / "tests/reference/fastsim_reference.csv").read_text()))}
    rows = []
    for r in live:
        key = (r["vehicle"], r["cycle"], r["quantity"])
        c = committed.get(key)
        a = float(r["value"])
        b = float(c["value"]) if c else math.nan
        rel = (a - b) / abs(b) if c and b != 0 else (0.0 if c and a == b else math.nan)
        rows.append({"vehicle": key[0], "cycle": key[1], "quantity": key[2], "unit": r["unit"], "fastsim_live": a,
                     "fastsim_committed": b, "rel_diff": rel,
                     "agrees": bool(c) and math.isclose(a, b, rel_tol=rtol, abs_tol=1e-12) and c["unit"] == r["unit"],
                     "fastsim_version_live": r["fastsim_version"],
                     "fastsim_version_committed": c["fastsim_version"] if c else "",
                     "tractive_power_max_rel_diff": conventions[(key[0], key[1])]})
    return pd.DataFrame(rows, columns=LIVE_COLUMNS)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="import_fastsim.py", description=__doc__.split("\n\n")[0])
    ap.add_argument("--check", action="store_true", help="compare with the committed files instead of writing")
    ap.add_argument("--out", type=Path, default=REPO, help="root directory to write under (default: the repository)")
    ap.add_argument("--table", type=Path, help="write FASTSim's results now beside the committed reference values "
                    "to this CSV (exit 1 if any differs)")
    args = ap.parse_args(argv)
    if args.table:
        from studies.output.files import write_csv

        table = live_table()
        write_csv(table, args.table)
        bad = table[~table["agrees"]]
        print(f"wrote {args.table}: {len(table)} FASTSim {FASTSIM_VERSION} values, {len(bad)} differ from the "
              "committed reference" + "".join(f"\n  {r.vehicle} {r.cycle} {r.quantity}: {r.fastsim_live} vs "
                                              f"{r.fastsim_committed}" for r in bad.itertuples()))
        return 1 if len(bad) else 0
    files = build(verbose=True)
    from studies.output.files import write_or_check

    return write_or_check(files, args.out, args.check, compare)


if __name__ == "__main__":
    sys.exit(main())
