"""The committed full reproduction: every section of paper_results.md recomputed from the committed records by the
composer (the answer, the reproducibility summary, the learnability map and its rule, the choice told, the paper's
scale, Table I in the chosen world and in the first, the verdict rules, both claims tables, the claims outside Table
I, the sensitivity studies, the search, the records' provenance) must be in the file, verbatim and in that order.
Only the title with its provenance stamp and the reference policies (played afresh by notebook 08) are not
rebuilt."""

import json
import re

import pytest

from famula_lib.experiments.paper.paper_results import paper_results_sections
from famula_lib.experiments.reading.claims import outside_table_claims
from famula_lib.experiments.reading.tables import SENSITIVITY_VARIANTS, wall_seconds
from famula_lib.experiments.registry.settings import SETTINGS, variant_setting
from famula_lib.experiments.runs.records import REPO_ROOT, RESULTS_DIR, load_records

FULL = RESULTS_DIR / "full"
NOT_REBUILT = ("# paper_results", "## Scale")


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
    rebuilt = paper_results_sections(records, "full", "-", {}, extra, sensitivity, search, wall_seconds(records))
    assert all(s.endswith("\n") and not s.endswith("\n\n") for s in rebuilt)  # one blank line between sections
    assert [s.split("\n", 1)[0].split(" (")[0] for s in rebuilt] == [
        "# paper_results: the paper's numbers beside ours", "<!-- answer: generated from the records; do not edit -->",
        "## Reproducibility summary", "## The learnability map", "### The choice, and how sure the records make it",
        "## Scale: reference policies", "## Table I at replay 100,000",
        "### The peer with the same memory", "## Is it our code?", "## Is it our world?",
        "## Beyond the paper: setting the clock", "## The memory axis: which replay do the paper's levels need?",
        "## Table I in the chosen world", "## Table I in the first world", "## Verdict rules",
        "## Claims of Section V, *train* reading", "## Claims of Section V, *greedy* reading",
        "## Claims measured outside Table I", "## Sensitivity: the verdicts under the paper's open choices",
        "## Hyperparameter search", "## Provenance of the records"]
    committed = (REPO_ROOT / "paper_results.md").read_text()
    at = 0
    for section in rebuilt:
        heading = section.split("\n", 1)[0]
        if heading.startswith(NOT_REBUILT):
            continue
        found = committed.find(section, at)
        assert found >= 0, f"paper_results.md's section {heading!r} is stale or out of place: rerun notebook 08 (full)"
        at = found + len(section)
    assert committed.endswith(rebuilt[-1])


def test_every_figure_paper_results_md_shows_is_committed():
    text = (REPO_ROOT / "paper_results.md").read_text()
    links = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", text)
    assert any(link.startswith("figures/") for link in links)
    import subprocess

    tracked = set(subprocess.run(["git", "ls-files", "figures"], cwd=REPO_ROOT, capture_output=True, text=True,
                                 check=True).stdout.split())
    missing = [link for link in links if link not in tracked]
    assert not missing, f"paper_results.md shows figures that git does not hold: {missing} (rerun notebook 08 or 04 "\
                        "with profile full, and commit its figures)"
