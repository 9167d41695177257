# The map of the study: one rule per study, every output under config["results"].
#
#   snakemake --cores 2                                  # everything, paper parameters
#   snakemake --cores 2 results/figures/bode.png         # one target
#   snakemake --cores 2 --configfile my_pack.yaml --config results=results/my_pack
#   snakemake --report results/report.html               # Snakemake's self-contained report
#
# Each rule calls the study's main() in studies/<name>.py, which calls model/.  The workflow
# profile (profiles/default) runs jobs as threads of this process, so numpy/control/matplotlib
# are imported once, not once per job.

import yaml
from pathlib import Path

from snakemake.utils import validate

configfile: "config/paper.yaml"

# --- validate before any job (studies/settings.py): the model's parameter rules, the JSON schema,
# the cross-field rules; then Snakemake's own validate() to fill the schema's defaults
from studies.settings import check_config, ConfigError
import model as _model

try:
    check_config(config)
    validate(config, "config/schema.yaml")
except (ConfigError, _model.ParameterError) as _err:
    raise SystemExit(f"Invalid configuration: {_err}") from None

R = config["results"].rstrip("/")
# The effective config (file + --configfile + --config), attached to every log.  Without the
# results path, so the logs' bytes do not depend on where they are written.
CONFIG_TEXT = yaml.safe_dump({k: v for k, v in config.items() if k != "results"}, sort_keys=True)
PARAMETERS = {k: config[k] for k in _model.Parameters.SECTIONS}
CODE = sorted(str(p) for p in Path("model").glob("*.py")) + ["studies/common.py"]


def study(name):
    return [f"studies/{name}.py"] + CODE


def cap(name):
    return f"studies/captions/{name}.rst"


TABLES = ["poles", "drivetrain_comparison", "pole_migration", "step_load", "regen", "startup", "bode",
          "bandwidth", "energy_balance", "claims"]
FIGURES = ["poles", "drivetrain_comparison", "pole_migration", "step_load", "soc", "regen", "startup", "bode"]
LOGS = ["step_load", "regen", "startup"]
OUTPUTS = ([f"{R}/tables/{t}.csv" for t in TABLES] + [f"{R}/figures/{f}.png" for f in FIGURES]
           + [f"{R}/logs/{s}.{ext}" for s in LOGS for ext in ("mcap", "rrd")] + [f"{R}/report.md"])


rule all:
    input:
        OUTPUTS,
        f"{R}/manifest.json",
        f"{R}/check.txt",


rule poles:
    input: study("poles")
    params: p=PARAMETERS
    output:
        table=report(f"{R}/tables/poles.csv", caption=cap("poles_table"), category="1. Baseline poles"),
        fig=report(f"{R}/figures/poles.png", caption=cap("poles"), category="1. Baseline poles"),
    run:
        from studies import poles
        poles.main(config, output.table, output.fig)


rule drivetrain_comparison:
    input: study("drivetrain_comparison")
    params: p=PARAMETERS
    output:
        table=report(f"{R}/tables/drivetrain_comparison.csv", caption=cap("drivetrain_comparison"), category="2. Drivetrain-only comparison"),
        fig=report(f"{R}/figures/drivetrain_comparison.png", caption=cap("drivetrain_comparison"), category="2. Drivetrain-only comparison"),
    run:
        from studies import drivetrain_comparison
        drivetrain_comparison.main(config, output.table, output.fig)


rule pole_migration:
    input: study("pole_migration")
    params: p=PARAMETERS, s=config["studies"]["pole_migration"]
    output:
        table=report(f"{R}/tables/pole_migration.csv", caption=cap("pole_migration"), category="3. Pole migration"),
        fig=report(f"{R}/figures/pole_migration.png", caption=cap("pole_migration"), category="3. Pole migration"),
    run:
        from studies import pole_migration
        pole_migration.main(config, output.table, output.fig)


rule step_load:
    input: study("step_load")
    params: p=PARAMETERS, s=config["studies"]["step_load"]
    output:
        table=report(f"{R}/tables/step_load.csv", caption=cap("step_load_table"), category="4. Step load"),
        fig=report(f"{R}/figures/step_load.png", caption=cap("step_load"), category="4. Step load"),
        soc=report(f"{R}/figures/soc.png", caption=cap("soc"), category="4. Step load"),
        mcap=f"{R}/logs/step_load.mcap",
        rrd=f"{R}/logs/step_load.rrd",
    run:
        from studies import step_load
        step_load.main(config, output.table, output.fig, output.soc, output.mcap, output.rrd, CONFIG_TEXT)


rule regen:
    input: study("regen")
    params: p=PARAMETERS, s=config["studies"]["step_load"], r=config["studies"]["regen"]
    output:
        table=report(f"{R}/tables/regen.csv", caption=cap("regen"), category="5. Regenerative operation"),
        fig=report(f"{R}/figures/regen.png", caption=cap("regen"), category="5. Regenerative operation"),
        mcap=f"{R}/logs/regen.mcap",
        rrd=f"{R}/logs/regen.rrd",
    run:
        from studies import regen
        regen.main(config, output.table, output.fig, output.mcap, output.rrd, CONFIG_TEXT)


rule startup:
    input: study("startup")
    params: p=PARAMETERS, s=config["studies"]["startup"]
    output:
        table=report(f"{R}/tables/startup.csv", caption=cap("startup"), category="4. Step load"),
        fig=report(f"{R}/figures/startup.png", caption=cap("startup"), category="4. Step load"),
        mcap=f"{R}/logs/startup.mcap",
        rrd=f"{R}/logs/startup.rrd",
    run:
        from studies import startup
        startup.main(config, output.table, output.fig, output.mcap, output.rrd, CONFIG_TEXT)


rule bode:
    input: study("bode")
    params: p=PARAMETERS, s=config["studies"]["bode"]
    output:
        bode=report(f"{R}/tables/bode.csv", caption=cap("bode_table"), category="6. Bode and bandwidth"),
        bandwidth=report(f"{R}/tables/bandwidth.csv", caption=cap("bandwidth"), category="6. Bode and bandwidth"),
        fig=report(f"{R}/figures/bode.png", caption=cap("bode"), category="6. Bode and bandwidth"),
    run:
        from studies import bode
        bode.main(config, output.bode, output.bandwidth, output.fig)


rule energy_balance:
    input: study("energy_balance") + study("step_load") + study("regen") + study("startup")
    params: p=PARAMETERS, s=config["studies"]
    output:
        table=report(f"{R}/tables/energy_balance.csv", caption=cap("energy_balance"), category="7. Checks"),
    run:
        from studies import energy_balance
        energy_balance.main(config, output.table)


rule claims:
    input: sorted(str(f) for f in Path("studies/claims").glob("*.py")) + CODE + study("regen")
    params: p=PARAMETERS, s=config["studies"]
    output:
        table=report(f"{R}/tables/claims.csv", caption=cap("claims"), category="8. Claims audit"),
    run:
        from studies import claims
        claims.main(config, output.table)


rule report_md:
    input:
        [f"{R}/tables/{t}.csv" for t in TABLES] + [f"{R}/figures/{f}.png" for f in FIGURES],
        "studies/report.py", "studies/paper_values.yaml",
    output: f"{R}/report.md"
    run:
        from studies import report as report_md
        report_md.main(config, R, output[0])


rule manifest:
    input: OUTPUTS, "studies/manifest.py"
    output: f"{R}/manifest.json"
    run:
        from studies import manifest
        manifest.main(config, R, OUTPUTS, output[0])


rule check:
    input: OUTPUTS, f"{R}/manifest.json", "studies/check.py", "studies/paper_values.yaml"
    output: f"{R}/check.txt"
    run:
        from studies import check
        check.main(R, output[0])
