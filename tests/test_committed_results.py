"""The committed full reproduction: every section of paper_results.md recomputed from the committed records (the
reproducibility summary, the learnability map and its rule, Table I in the chosen world and in the first, the verdict
rules, both claims tables, the claims outside Table I, the sensitivity studies, the search, the records' provenance)
must be what the file says. Only the provenance line and the reference policies (played afresh by notebook 07) are
not rebuilt."""

import json
import re

import pytest

from famula_lib.experiments.paper.learnability_map import with_learnability
from famula_lib.experiments.paper.paper_results import paper_results_markdown
from famula_lib.experiments.paper.paper_scale_report import with_sections
from famula_lib.experiments.reading.claims import outside_table_claims
from famula_lib.experiments.reading.tables import SENSITIVITY_VARIANTS, wall_seconds
from famula_lib.experiments.registry.settings import SETTINGS, variant_setting
from famula_lib.experiments.runs.records import REPO_ROOT, RESULTS_DIR, load_records
from famula_lib.experiments.studies.chosen_world import with_chosen_world

FULL = RESULTS_DIR / "full"
NOT_REBUILT = ("# paper_results", "## Scale")


def sections(text: str) -> dict[str, str]:
    """``{heading line: the section's text up to the next "## " heading}``."""
    parts = re.split(r"(?m)^(?=#{1,2} )", text)
    return {p.splitlines()[0]: p.strip() for p in parts if p.strip()}


def test_sections_split_on_headings():
    s = sections("# t\n\na\n\n## One\n\nb\n### sub\n\n## Two\nc\n")
    assert s == {"# t": "# t\n\na", "## One": "## One\n\nb\n### sub", "## Two": "## Two\nc"}


@pytest.mark.skipif(not all((FULL / name / "meta.json").exists() for name in SETTINGS),
                    reason="no complete committed full reproduction in results/full yet")
def test_paper_results_md_says_what_the_committed_records_say():
    records = {name: load_records(name, "full", check_code=False) for name in SETTINGS}
    for rec in records.values():  # every run of the paper's protocol is there
        assert rec.scores.shape == (25, 100) and rec.greedy_scores.shape == (25, 100)
    qn_path = FULL / "q_network.json"
    qn = json.loads(qn_path.read_text()) if qn_path.exists() else None
    learners = [n for n, s in SETTINGS.items() if s.learner]
    sensitivity = {v: {n: load_records(variant_setting(n, v), "sensitivity", check_code=False) for n in learners}
                   for v in SENSITIVITY_VARIANTS}
    search_path = RESULTS_DIR / "search" / "summary.json"
    search = json.loads(search_path.read_text()) if search_path.exists() else []
    extra = outside_table_claims(records, qn, first=10, last=10)
    expected = paper_results_markdown(records, "full", "-", {}, extra, sensitivity, search, wall_seconds(records))
    expected = with_sections(with_chosen_world(with_learnability(expected), records, "full"))
    committed = sections((REPO_ROOT / "paper_results.md").read_text())
    rebuilt = {h: body for h, body in sections(expected).items() if not h.startswith(NOT_REBUILT)}
    assert len(rebuilt) >= 10
    assert any(h.startswith("## Table I in the chosen world") for h in rebuilt)
    assert any(h.startswith("## Table I at the paper's scale") for h in rebuilt)
    for heading, body in rebuilt.items():
        assert heading in committed, f"paper_results.md lacks the section {heading!r}: rerun notebook 07 (full)"
        assert committed[heading] == body, f"paper_results.md's section {heading!r} is stale: rerun notebook 07"


def test_every_figure_paper_results_md_shows_is_committed():
    text = (REPO_ROOT / "paper_results.md").read_text()
    links = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", text)
    assert any(link.startswith("figures/") for link in links)
    import subprocess

    tracked = set(subprocess.run(["git", "ls-files", "figures"], cwd=REPO_ROOT, capture_output=True, text=True,
                                 check=True).stdout.split())
    missing = [link for link in links if link not in tracked]
    assert not missing, f"paper_results.md shows figures that git does not hold: {missing} (rerun notebook 07 or 08 "\
                        "with profile full, and commit its figures)"
