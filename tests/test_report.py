"""What the project *says* about its numbers (issue #10, "say only what the numbers show").

- every number the README's "What the paper says" section quotes is recomputed here from the
  tables the studies compute at the paper's parameters (the text and the table column named beside
  it must agree at the printed rounding);
- a report for parameters other than the paper's says so at the top (the differing keys with
  their paper values, the paper's columns for reference only) and shows the physical warnings;
- the claims section is a verdict table (one row per claim) followed by the evidence, each claim once;
- the bandwidth convention is the one constant of ``model.analysis.frequency``; the README stands on its own.
"""

from __future__ import annotations

import inspect
import re

import numpy as np
import pandas as pd
import pytest
import yaml

import model
from conftest import REPO
from studies import bode, energy_balance, pole_migration, regen, registry, report, startup, step_load
from studies.check import PAPER_VALUES
from studies.claims import one_line
from studies.claims import report_section as claims_section

README = REPO / "README.md"
PAPER_TITLE = ("Unified State-Space Modelling of EV Powertrain Dynamics Integrating Thevenin Battery and "
               "PMSM Subsystem")


def _flat(text: str) -> str:
    return " ".join(text.split())


@pytest.fixture(scope="module")
def config() -> dict:
    with open(REPO / "config" / "paper.yaml") as f:
        return yaml.safe_load(f)


@pytest.fixture(scope="module")
def paper_values() -> dict:
    return yaml.safe_load(PAPER_VALUES.read_text())


@pytest.fixture(scope="module")
def tables(config) -> dict[str, pd.DataFrame]:
    """The tables the README quotes, computed by the studies at the paper's parameters."""
    p = model.Parameters.from_config(config)
    out = {"regen": regen.compute(p, regen.STUDY.settings(config))[0],
           "step_load": step_load.compute(p, step_load.STUDY.settings(config))[0],
           "startup": startup.compute(p, startup.STUDY.settings(config))[0],
           "bandwidth": bode.compute(p, bode.STUDY.settings(config))[1],
           "pole_migration": pole_migration.compute(p, pole_migration.STUDY.settings(config)),
           "energy_balance": energy_balance.compute(p, energy_balance.STUDY.settings(config))}
    return out


def _row(df: pd.DataFrame, **where) -> pd.Series:
    sel = df
    for k, v in where.items():
        sel = sel[sel[k] == v]
    assert len(sel) == 1, f"{where}: {len(sel)} rows"
    return sel.iloc[0]


def readme_quotes(t: dict, config: dict) -> list[tuple[str, tuple]]:
    """``(template, values)``: ``template.format(*values)`` must appear in the README (whitespace-normalised)."""
    b = config["battery"]
    mot_p = _row(t["regen"], case="motoring", formulation="paper")
    mot_t = _row(t["regen"], case="motoring", formulation="thevenin")
    step = _row(t["step_load"], formulation="paper", start="equilibrium")
    up = _row(t["startup"], formulation="paper")
    bw = t["bandwidth"][t["bandwidth"]["input"] == "Voc"].set_index("model")["bandwidth_rad_s"]
    pm = t["pole_migration"]
    rs0 = pm[(pm["parameter"] == "Rs") & (pm["value"] == 0.0)]["drivetrain_damping_ratio"].iloc[0]
    rth = pm[pm["parameter"] == "Rth"]["drivetrain_damping_ratio"]
    assert f"{rth.min():.3f}" == f"{rth.max():.3f}", "the damping ratio is no longer flat over the Rth sweep"
    eb = t["energy_balance"]
    run6 = _row(eb, study="step_load", case="start=equilibrium", formulation="paper")
    long = eb[(eb["formulation"] == "paper") & eb["case"].str.startswith("soc_horizon")].iloc[0]
    rc = b["Rth"] * b["Cth"]
    return [
        ("rises from {:.3f} at `Rs = 0` to {:.3f} at the paper's `Rs`, and stays at {:.3f} over the whole `Rth` sweep",
         (rs0, pm[(pm["parameter"] == "Rs") & (pm["value"] == b["Rs"])]["drivetrain_damping_ratio"].iloc[0],
          rth.iloc[0])),
        ("({:.1f} V on the {:g} s horizon, `vterm_sag_V`)", (step["vterm_sag_V"], step["horizon_s"])),
        ("covers 90 % of its change in {:.2f} s (`ia_rise_90pct_s`", (mot_p["ia_rise_90pct_s"],)),
        ("one electrical time constant ({:.0f} ms, `electrical_time_constant_s`) after the step only {:.2f} V of the sag",
         (1e3 * mot_p["electrical_time_constant_s"], mot_p["vterm_sag_at_electrical_tau_V"])),
        ("`equilibrium_speed_drop_rad_s` ({:.2f} rad/s)", (step["equilibrium_speed_drop_rad_s"],)),
        ("`speed_drop_rad_s` ({:.2f} rad/s, {:.0f} % short of the equilibrium drop, because the {:.0f} s "
         "electrochemical mode is still running at {:g} s)",
         (step["speed_drop_rad_s"], 100 * (1 - step["speed_drop_rad_s"] / step["equilibrium_speed_drop_rad_s"]), rc,
          step["horizon_s"])),
        ("({:.4f} rad/s, model `unified` in `tables/bandwidth.csv`)", (bw["unified"],)),
        ("the bandwidth ({:.2f} rad/s, `unified_thevenin`)", (bw["unified_thevenin"],)),
        ("gives {:.1f} rad/s (`drivetrain_only`)", (bw["drivetrain_only"],)),
        ("the current rushes to {:.0f} A and the terminal voltage falls to {:.1f} V",
         (up["peak_current_A"], up["min_vterm_V"])),
        ("holds `Cth Vc^2 / 2` = {:.0f} MJ (`cth_stored_energy_J`", (mot_p["cth_stored_energy_J"] / 1e6,)),
        ("an ideal {:.0f} kWh capacitor beside a {:.0f} kWh pack (`Voc Qnom`)",
         (mot_p["cth_stored_energy_J"] / 3.6e6, b["Voc"] * b["Qnom_Ah"] / 1e3)),
        ("Over the {:g} s after the step (much shorter than `Rth Cth` = {:g} s) it supplies {:.0f} % of the energy",
         (mot_p["horizon_s"] - mot_p["t_step_s"], rc, 100 * mot_p["capacitor_share"])),
        ("over the {:g} s SOC run the source supplies {:.0f} %", (long["horizon_s"], 100 * (1 - long["capacitor_share"]))),
        ("stores {:.0f} J in `Cth` over the same step (`capacitor_energy_J`, thevenin)", (-mot_t["capacitor_energy_J"],)),
        ("In the {:g} s motoring run SOC counts {:.0f} C (`charge_C`", (run6["horizon_s"], run6["charge_C"])),
        ("of which {:.0f} C came out of the source (`source_charge_C`)", (run6["source_charge_C"],)),
    ]


def test_readme_numbers_come_from_the_tables(tables, config):
    text = _flat(README.read_text())
    quotes = readme_quotes(tables, config)
    missing = [tpl.format(*vals) for tpl, vals in quotes if _flat(tpl.format(*vals)) not in text]
    assert not missing, "README text disagrees with the tables (expected these phrases):\n" + "\n".join(missing)


def test_readme_quotes_every_number_of_its_findings_section(tables, config):
    """No number in the findings section escapes the check above (except parameter-free ones: % of a
    90 % rise, Fig./Section numbers, `Rs = 0`, 1/sqrt(2), -3 dB)."""
    text = README.read_text()
    section = text[text.index("## What the paper says"):text.index("## Outputs")]
    checked = _flat(" ".join(tpl.format(*vals) for tpl, vals in readme_quotes(tables, config)))
    allowed = {"3", "4", "5", "6", "8", "10", "11", "12", "1", "2", "0", "90", "6.2", "6.4.2", "8.1", "5.3", "-3"}
    numbers = set(re.findall(r"(?<![\w.])-?\d+(?:\.\d+)?(?![\w.])", _flat(section)))
    stray = sorted(n for n in numbers - allowed if n not in re.findall(r"-?\d+(?:\.\d+)?", checked))
    assert not stray, f"numbers in the README's findings that no test recomputes: {stray}"


def test_readme_stands_alone():
    text = README.read_text()
    assert PAPER_TITLE in _flat(text).replace("*", "")
    assert "../" not in text, "the README points outside the repository"
    assert "/work/" not in text


# ---------------------------------------------------------------------------------- report header
def test_paper_parameters_report_is_titled_reproduced(config, paper_values):
    head = report.header(config, paper_values)
    assert head[0] == "# EV powertrain study: reproduced results"
    assert report.differences(config, paper_values) == []
    assert not any("reference only" in line for line in head)


def test_own_parameters_report_says_so_at_the_top(config, paper_values):
    config = {**config, "battery": {**config["battery"], "Rs": 0.08}}
    head = report.header(config, paper_values)
    assert "not the paper's" in head[0] and "reproduced" not in head[0]
    assert report.differences(config, paper_values) == [("battery.Rs", 0.08, 0.04)]
    top = "\n".join(head[:6])
    assert "reference only" in top
    assert "| battery.Rs | 0.08 | 0.04 |" in top
    assert "| parameter | value | paper value |" in top


def test_physical_warnings_are_shown_before_anything_else(config, paper_values):
    config = {**config, "drivetrain": {**config["drivetrain"], "Kt": 1.1}}
    warnings = model.Parameters.from_config(config).physical_warnings()
    assert warnings, "Kt != Kv must produce a physical warning"
    head = report.header(config, paper_values)
    generated = next(i for i, line in enumerate(head) if line.startswith("Generated by"))
    for w in warnings:
        assert f"- {w}" in head[:generated]
    assert ("drivetrain.Kt", 1.1, 1.0) in report.differences(config, paper_values)


def test_paper_parameters_show_no_physical_warning(config, paper_values):
    assert not any("warning" in line.lower() for line in report.header(config, paper_values))


# ---------------------------------------------------------------------------------- claims section
@pytest.fixture(scope="module")
def claims_table() -> pd.DataFrame:
    return pd.read_csv(REPO / "tests" / "reference" / "claims.csv")


def test_claims_section_verdict_table_first_then_each_claim_once(claims_table):
    lines = "\n".join(claims_section({"claims": claims_table}, {})).split("\n")
    head = next(i for i, line in enumerate(lines) if line.startswith("| id | verdict | claim |"))
    evidence = lines.index("### Evidence")
    assert head < evidence
    rows = [line for line in lines[head + 2:evidence] if line.startswith("| ")]
    ids = list(dict.fromkeys(claims_table["id"]))
    assert [r.split(" | ")[0][2:] for r in rows] == ids                      # one row per claim, in order
    body = "\n".join(lines[evidence:])
    for i, g in claims_table.groupby("id", sort=False):
        full = " ".join(g["claim"].iloc[0].split())
        assert body.count(f"**{i}** (") == 1, i
        assert len(one_line(full)) <= 100
        for _, r in g.iterrows():                                             # every row's evidence, once
            assert body.count(str(r["evidence"])) >= 1, (i, r["formulation"])


def test_claims_verdict_names_the_formulations_when_they_differ(claims_table):
    lines = "\n".join(claims_section({"claims": claims_table}, {})).split("\n")
    g = claims_table[claims_table["id"] == "6.3-b"]
    row = next(line for line in lines if line.startswith("| 6.3-b |"))
    for f, v in zip(g["formulation"], g["verdict"]):
        assert f"{f}: {v}" in row


def test_one_line_cuts_at_a_word():
    assert one_line("short claim") == "short claim"
    cut = one_line("word " * 40, 30)
    assert len(cut) <= 30 and cut.endswith("...") and "wor..." not in cut


# ---------------------------------------------------------------------------------- conventions
def test_bode_figure_uses_the_one_bandwidth_convention():
    src = inspect.getsource(bode)
    assert "3.0103" not in src and "BANDWIDTH_DB" in src
    assert np.isclose(model.analysis.frequency.BANDWIDTH_DB, -3.0103, atol=1e-4)


def test_new_energy_columns_tell_the_formulations_apart(tables, config):
    """The source/capacitor split differs between the formulations although the terminals agree."""
    r, eb = tables["regen"], tables["energy_balance"]
    for case in ("motoring", "regen"):
        a, b = _row(r, case=case, formulation="paper"), _row(r, case=case, formulation="thevenin")
        assert np.isclose(a["battery_energy_J"], b["battery_energy_J"], rtol=1e-9)      # same at the terminals
        assert abs(b["capacitor_share"]) < 1e-3 < abs(a["capacitor_share"] - 0.5)
        vc = config["initial_state"]["Vc"]
        assert np.isclose(a["cth_stored_energy_J"], config["battery"]["Cth"] * vc ** 2 / 2, rtol=1e-2)
    paper = eb[eb["formulation"] == "paper"]
    thev = eb[eb["formulation"] == "thevenin"]
    np.testing.assert_allclose(thev["source_charge_C"], thev["charge_C"], rtol=1e-9)  # series: one current
    assert (paper["source_charge_C"] < 0.2 * paper["charge_C"].abs()).any()


def test_sag_follows_the_current(tables):
    r = _row(tables["regen"], case="motoring", formulation="paper")
    assert r["ia_rise_90pct_s"] > 10 * r["electrical_time_constant_s"]
    assert abs(r["vterm_sag_at_electrical_tau_V"]) < 0.1 * abs(r["vterm_sag_V"])


def test_new_columns_are_in_the_report_sections(tables):
    lines = regen.report_section({"regen": tables["regen"]}, {"paper": yaml.safe_load(PAPER_VALUES.read_text())})
    text = "\n".join(lines)
    for col in ("capacitor_share", "cth_stored_energy_J", "ia_rise_90pct_s", "vterm_sag_at_electrical_tau_V"):
        assert col in text
    assert "overrunning" in text


@pytest.mark.pipeline
def test_built_report_starts_with_the_header(pipeline_results, config):
    text = (pipeline_results / registry.REPORT).read_text()
    assert text.startswith("# EV powertrain study: reproduced results\n")
    assert "### Evidence" in text and "direct-on-line" in text and "overrunning" in text


# ---------------------------------------------------------------------------------- summary and numbering
def test_parameters_are_a_table_not_a_dict(config, paper_values):
    text = "\n".join(report.header(config, paper_values))
    assert "{'" not in text and "| parameter | value | unit |" in text
    assert "| battery.Rs | 0.04 | Ohm |" in text and "| drivetrain.Jeq | 1.5 | kg m^2 |" in text


def test_anchor_is_githubs_slug():
    from studies.output.markdown import anchor, link

    assert anchor("## 4. Step load (Section 6.2, Figs. 10-11)") == "4-step-load-section-62-figs-10-11"
    assert anchor("## 8. Claims audit") == "8-claims-audit"
    assert link("## 8. Claims audit", "claims") == "[claims](#8-claims-audit)"


def test_section_numbers_have_no_gaps_and_name_no_study_twice():
    numbers = registry.section_numbers()
    assert sorted(numbers.values()) == list(range(1, len(numbers) + 1))
    for s in registry.studies():
        assert registry.numbered_category(s) == f"{numbers[s.category]}. {s.category}"
        assert not s.category[:1].isdigit(), s.name              # the number comes from the registry only


def test_claim_counts_one_verdict_per_claim(claims_table):
    counts = report.claim_counts(claims_table)
    assert sum(len(v) for v in counts.values()) == claims_table["id"].nunique()
    for cid, g in claims_table.groupby("id"):
        want = g["verdict"].iloc[0] if g["verdict"].nunique() == 1 else "differs by formulation"
        assert cid in counts[want]


@pytest.mark.pipeline
def test_report_opens_with_a_computed_summary(pipeline_results):
    text = (pipeline_results / registry.REPORT).read_text()
    heads = re.findall(r"^## (.*)$", text, re.M)
    assert heads[0] == "Summary"
    numbered = [int(h.split(".", 1)[0]) for h in heads[1:]]
    assert numbered == list(range(1, len(numbered) + 1))               # no gaps
    summary = text[text.index("## Summary"):text.index("## 1. ")]
    from studies.output.markdown import anchor
    for h in heads[1:]:
        assert f"(#{anchor('## ' + h)})" in summary                     # every section linked
    assert not re.search(r"\bissues?\s*#?\d", text, re.I)               # no tracker numbers in the text
    # the claims counts, recomputed from the table
    cl = pd.read_csv(pipeline_results / "tables" / "claims.csv")
    per_id = cl.groupby("id")["verdict"].agg(lambda v: v.iloc[0] if v.nunique() == 1 else "differs by formulation")
    assert f"{per_id.size} claims, one verdict each" in summary
    for verdict, n in per_id.value_counts().items():
        assert f"{n} {verdict}" in summary
    for cid in cl[cl["verdict"] == "contradicted"]["id"].unique():
        assert f"  - {cid}: " in summary
    # the check's count on the tables: check.txt's PASS lines without the file and manifest checks
    lines = (pipeline_results / "check.txt").read_text().splitlines()
    table_passes = [l for l in lines if l.startswith("PASS") and "declared outputs present" not in l
                    and "manifest:" not in l]
    assert not any(l.startswith("FAIL") for l in lines)
    assert f"**Results check**: {len(table_passes)} passed, 0 failed on the tables" in summary
    assert "Reproduced to the paper's printed digits** (3 of 3 pole comparisons" in summary


# ---------------------------------------------------------------------------------- HTML report captions
@pytest.mark.parametrize("caption", sorted(p.name for p in registry.CAPTIONS.glob("*.rst")))
def test_caption_renders_without_docutils_messages(caption):
    # Snakemake renders a caption as a Jinja template, then reST by docutils (snakemake.report): a bare
    # |...| is a substitution reference and prints "(ERROR/3) Undefined substitution referenced"
    import io

    import jinja2
    from docutils.core import publish_parts

    text = jinja2.Environment().from_string((registry.CAPTIONS / caption).read_text()).render()
    messages = io.StringIO()
    body = publish_parts(text, writer_name="html",
                         settings_overrides={"warning_stream": messages, "report_level": 1, "halt_level": 5})["body"]
    assert messages.getvalue() == "", messages.getvalue()
    assert "system-message" not in body and not re.search(r"\bissue \d", text)


def test_bulk_tables_stay_out_of_the_html_report():
    samples = registry.tables()["monte_carlo_samples"]
    assert samples.html is False and samples.caption_path().is_file()
    assert all(o.html for stem, o in registry.tables().items() if stem != "monte_carlo_samples")
