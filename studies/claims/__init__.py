"""Claims audit: every qualitative claim of the paper's Sections 6.2-6.4 and 8.1, turned into a
computed test with a threshold and a verdict.

``compute(p, settings)`` is pure: it evaluates the model at the parameters ``p`` with the study
settings ``settings`` (the pipeline config's ``studies`` section; the full config is accepted too)
and returns one row per (claim, formulation).  Nothing is hard-coded: each verdict is the outcome
of comparing a number measured on the model with a threshold, so it flips when the parameters make
the opposite true (``tests/test_claims.py`` shows the flips).  ``docs/claims.md`` gives, for each
claim, the paper's words, the test, why the test is a fair reading and what flips it.

Layout: one module per paper section (:mod:`.section_6_2`, :mod:`.section_6_3`,
:mod:`.section_6_4_1` ... :mod:`.section_6_4_5`, :mod:`.section_8_1`), each a function
``claims(context) -> list[Claim]``; :mod:`.shared` holds the thresholds, the row record
:class:`~.shared.Claim` and the shared :class:`~.shared.Context` (simulations computed once).

Columns: ``id, section, claim, test, measured, threshold, verdict, formulation, evidence``.
``verdict`` is one of :data:`VERDICTS`; ``measured``/``threshold`` are floats (blank only for
"not testable"; never inf); ``formulation`` is ``paper``, ``thevenin`` or ``both`` (``both``: the
quantity is identical in the two formulations, e.g. poles, ``ia``, ``wm``, ``SOC``, ``Vterm`` at
constant ``Voc``).  Rows whose claim involves ``Voc`` as an input or the meaning of ``Vc`` come
twice; the capacitor-voltage rows are evaluated on the internal node voltage in both
(:func:`model.core.statespace.node_voltage`), so they compare like with like; 6.3-b adds a ``both`` row
comparing the two formulations' bandwidths.

Report (:func:`report_section`, section 8 of ``report.md``): a short verdict table first, one row
per claim id (verdict, the claim cut to one line by :func:`one_line`; when the formulations are
judged separately the verdict names each, ``paper: ...; thevenin: ...``), then the evidence, each
claim once: its full text and test, then per formulation the measured value, threshold, verdict and
evidence text.

Model functions behind the rows: :func:`model.analysis.modes`, :func:`model.analysis.modes.drivetrain_pair` and
:func:`model.analysis.modes.drivetrain_damping_ratio` (the drivetrain pair, one rule for every study),
:func:`model.analysis.modes.modal_split`, :func:`model.bandwidth` / :func:`model.analysis.frequency.evaluate` (Bode),
:func:`model.analysis.transient.rise_time`, :func:`model.core.simulate` via :func:`studies.common.step_simulation`
and :func:`model.analysis.transient.load_step_response` (load steps), :func:`model.equilibrium` (post-step
steady states, horizon-independent), :func:`model.analysis.transient.step_metrics`,
:func:`studies.regen.mirror_deviation` (regen vs motoring), :func:`model.analysis.energy.energies`,
:func:`model.analysis.frequency.resonant_peak_db` and :func:`model.analysis.transient.step_overshoot_pct` (6.3-b: is the
Voc -> wm response first-order-like?).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import pandas as pd

import model
from studies import common

from . import (section_6_2, section_6_3, section_6_4_1, section_6_4_2, section_6_4_3, section_6_4_4, section_6_4_5,
               section_8_1)
from .shared import (ALTERED_SHIFT, BANDWIDTH_FACTOR, COLUMNS, CONTRADICTED, ENERGY_ASYMMETRY, ENERGY_ASYMMETRY_MIN,
                     FIRST_ORDER_OVERSHOOT_PCT, FIRST_ORDER_PEAK_DB, IMMEDIATE_SHARE, IMMEDIATE_WINDOW_S,
                     INTERACTION_SHIFT, LONGER_TIME_CONSTANT, MARGIN_REL, MIRROR_ASYMMETRY, MONO_TOL, NOT_TESTABLE,
                     OVERSHOOT_TREND_PP, PARTLY, REPRODUCED, RESPONSE_TIME_TOL, SAG_AMPLIFIED, SCALE_SEPARATION,
                     SLOW_SHARE, SOC_QUASI_CONSTANT, STRESS_REL, TREND_REL, VERDICTS, VISIBLE_OVERSHOOT_PCT,
                     VOC_STEP_REL, WEAK_INTERACTION_SHIFT, Claim, Context)

__all__ = ["COLUMNS", "VERDICTS", "REPRODUCED", "PARTLY", "CONTRADICTED", "NOT_TESTABLE", "Claim", "Context",
           "SECTIONS", "compute", "main", "STUDY"]

#: the section modules, in the table's row order
SECTIONS = (section_6_2, section_6_3, section_6_4_1, section_6_4_2, section_6_4_3, section_6_4_4, section_6_4_5,
            section_8_1)

# ============================================================================ STUDY DECLARATION (begin)
# The claims audit's entry in the study registry (studies/registry.py): its output, the config it
# reads (the whole config["studies"]), its caption and report category, and its section of report.md.
# Self-contained: it needs only studies.registry and studies.output.markdown.
from studies import registry as _registry  # noqa: E402


#: the longest "one-line claim" of the report's verdict table (characters; cut at a word boundary)
ONE_LINE = 100


def one_line(text: str, width: int = ONE_LINE) -> str:
    """``text`` on one line, cut at a word boundary to at most ``width`` characters (``...`` marks a cut)."""
    text = " ".join(str(text).split())
    if len(text) <= width:
        return text
    return text[: text.rfind(" ", 0, width - 3)].rstrip(" ,;:") + "..."


def _verdict(rows) -> str:
    """One verdict for a claim, or one per formulation (``paper: ...; thevenin: ...``) when they differ
    or a ``both`` row compares them."""
    verdicts = list(rows["verdict"])
    if len(set(verdicts)) == 1 and not (len(rows) > 1 and "both" in set(rows["formulation"])):
        return verdicts[0]
    return "; ".join(f"{f}: {v}" for f, v in zip(rows["formulation"], verdicts))


def report_section(t: dict, ctx: dict) -> list[str]:
    """Section 8 of report.md: a short verdict table (one row per claim id: verdict, one-line claim),
    then the evidence, each claim once (its full text and test, then per formulation the measured
    value, threshold, verdict and evidence)."""
    from studies.output.markdown import fmt, md_table

    cl = t["claims"]
    ids = list(dict.fromkeys(cl["id"]))
    groups = {i: cl[cl["id"] == i] for i in ids}
    verdicts = pd.DataFrame([{"id": i, "verdict": _verdict(g), "claim": one_line(g["claim"].iloc[0])}
                             for i, g in groups.items()])
    out = ["## Claims audit", "",
           "Each qualitative claim of the paper, the quantitative test applied at these parameters and the verdict "
           "(full text: `tables/claims.csv`, method: `docs/claims.md`). Where the two formulations are judged "
           "separately the verdict names each (`paper`, `thevenin`; `both`: a quantity identical in the two, or "
           "a comparison of them).", "",
           md_table(verdicts), "", "### Evidence", ""]
    for i, g in groups.items():
        first = g.iloc[0]
        out += [f"**{i}** ({first['section']}). {' '.join(str(first['claim']).split())}", "",
                f"Test: {first['test']}", ""]
        for _, r in g.iterrows():
            out.append(f"- `{r['formulation']}`: **{r['verdict']}** (measured {fmt(r['measured'])}, threshold "
                       f"{fmt(r['threshold'])}). {r['evidence']}")
        out.append("")
    return out


STUDY = _registry.Study(
    name="claims", order=80, category="Claims audit", reads=_registry.ALL, uses=("regen",),
    outputs={
        "table": _registry.table("tables/claims.csv", "claims", golden=True,
                                 columns=["id", "section", "claim", "test", "measured", "threshold", "verdict"],
                                 blanks={"measured": lambda df: df["verdict"] == "not testable",
                                         "threshold": lambda df: df["verdict"] == "not testable"}),
    },
    report=report_section,
)
# ============================================================================ STUDY DECLARATION (end)


def _studies_settings(settings: Mapping[str, Any]) -> Mapping[str, Any]:
    """The ``studies`` section: ``settings`` itself, or ``settings["studies"]`` if given the full config."""
    return settings["studies"] if "studies" in settings else settings


def claims(p: model.Parameters, settings: Mapping[str, Any]) -> list[Claim]:
    """Every tested claim at parameters ``p`` (settings as for :func:`compute`), as records."""
    c = Context(p, _studies_settings(settings))
    return [claim for section in SECTIONS for claim in section.claims(c)]


def compute(p: model.Parameters, settings: Mapping[str, Any]) -> pd.DataFrame:
    """The claims table at parameters ``p`` with the study settings ``settings`` (pure).

    ``settings`` is the pipeline config's ``studies`` section (``config["studies"]``); for backward
    compatibility the full config is accepted too (a mapping with a ``studies`` key).
    """
    df = pd.DataFrame([c.row() for c in claims(p, settings)], columns=COLUMNS)
    df["measured"] = df["measured"].astype(float)
    df["threshold"] = df["threshold"].astype(float)
    return df


def main(config: dict[str, Any], outputs, config_text: str | None = None) -> None:
    """Compute the claims table at the configured parameters and write it to ``outputs["table"]``
    (``outputs`` may also be the path itself, the former ``main(config, out_csv)``)."""
    from studies.output import write_csv

    out_csv = outputs["table"] if isinstance(outputs, Mapping) else outputs
    write_csv(compute(common.parameters(config), STUDY.settings(config)), out_csv)


if __name__ == "__main__":  # run as a package: python -m studies.claims (studies/claims/__main__.py)
    from studies import cli as _cli

    raise SystemExit(_cli.main(STUDY))
