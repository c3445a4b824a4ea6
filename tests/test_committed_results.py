"""The committed full reproduction: Table I recomputed from the committed records must be what paper_results.md says."""

import pytest

from famula_lib.experiments.experiment import REPO_ROOT, RESULTS_DIR, SETTINGS, load_records
from famula_lib.experiments.report import TABLE_I_HEADER, markdown_table, table_i_rows

FULL = RESULTS_DIR / "full"


@pytest.mark.skipif(not all((FULL / name / "meta.json").exists() for name in SETTINGS),
                    reason="no complete committed full reproduction in results/full yet")
def test_paper_results_md_says_what_the_committed_records_say():
    records = {name: load_records(name, "full", check_code=False) for name in SETTINGS}
    table = markdown_table(TABLE_I_HEADER, table_i_rows(records))
    text = (REPO_ROOT / "paper_results.md").read_text()
    assert table in text
    for rec in records.values():  # every run of the paper's protocol is there
        assert rec.scores.shape == (25, 100) and rec.greedy_scores.shape == (25, 100)
