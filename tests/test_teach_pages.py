"""The teach profile's executed section notebooks, published beside the full ones (famula_lib/artifact/outputs.py;
issue "course", item 3), and every committed executed notebook checked against its source: a page is of the code its
source holds now, or the test names the cells to rerun."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from famula_lib.artifact import pipeline
from famula_lib.artifact.notebook_sources import EXECUTED_DIR, NOTEBOOKS_DIR, stale_code_cells
from famula_lib.artifact.outputs import TEACH_PAGES_DIR, TeachPageError, page_stamp, teach_notebooks
from famula_lib.artifact.outputs import publish_teach as publish

STAMP = "profile {profile} | code {code} | 2026-12-22 12:00 UTC | wall time 12.5 s\n"


def _executed(profile: str = "teach", code: str = "abc1234", links: str = "") -> dict:
    def cell(source, tags=(), outputs=()):
        return {"cell_type": "code", "execution_count": 1, "metadata": {"tags": list(tags)}, "outputs": list(outputs),
                "source": source}
    return {"nbformat": 4, "nbformat_minor": 5, "metadata": {}, "cells": [
        {"cell_type": "markdown", "metadata": {}, "source": f"# 02 · B\n\n{links}"},
        cell('profile = "quick"', tags=["parameters"]),
        cell(f'# Parameters\nprofile = "{profile}"\n', tags=["injected-parameters"]),
        cell("provenance(profile)", outputs=[{"output_type": "stream", "name": "stdout",
                                              "text": STAMP.format(profile=profile, code=code)}]),
    ]}


@pytest.fixture
def repo(tmp_path):
    notebooks = tmp_path / "notebooks"
    notebooks.mkdir()
    (notebooks / "01_a.py").write_text("# %%\nx = 1\n")
    (notebooks / "02_b.py").write_text("# %%\ngroup = profile_group('V-A', profile)\n")
    (notebooks / "03_c.py").write_text("# %%\ngroup = profile_group('V-B', profile)\n")
    built = tmp_path / "build" / "executed" / "teach"
    built.mkdir(parents=True)
    links = "See [01](01_a.ipynb), [03](03_c.ipynb#claims) and [the report](../../paper_results.md)."
    for stem in ("02_b", "03_c"):
        (built / f"{stem}.ipynb").write_text(json.dumps(_executed(links=links)))
    return notebooks, built, tmp_path / "out"


def test_the_notebooks_that_train_at_teach_are_the_three_sections():
    assert teach_notebooks() == ["05_reward_structure", "06_exploration", "07_regularization"]


def test_publish_adds_a_note_and_points_unpublished_notebooks_at_their_full_page(repo):
    notebooks, built, out = repo
    written = publish(built, out, notebooks)
    assert [p.name for p in written] == ["02_b.ipynb", "03_c.ipynb"]
    page = json.loads((out / "02_b.ipynb").read_text())
    banner, title = page["cells"][0], page["cells"][1]
    assert banner["cell_type"] == "markdown" and "Trained small while you watch" in banner["source"]
    assert "code abc1234" in banner["source"] and "(../02_b.ipynb)" in banner["source"]
    assert "[01](../01_a.ipynb)" in title["source"]  # not published at teach: its full page
    assert "[03](03_c.ipynb#claims)" in title["source"]  # published beside it: kept
    assert "(../../paper_results.md)" in title["source"]  # the same depth as build/executed/teach: kept
    assert page["cells"][1:] != [] and page_stamp(page)["profile"] == "teach"


@pytest.mark.parametrize("profile, code, message", [("quick", "abc1234", "not executed with profile teach"),
                                                    ("teach", "abc1234+dirty", "uncommitted code")])
def test_publish_refuses_a_page_of_another_profile_or_of_uncommitted_code(repo, profile, code, message):
    notebooks, built, out = repo
    (built / "03_c.ipynb").write_text(json.dumps(_executed(profile, code)))
    with pytest.raises(TeachPageError, match=message):
        publish(built, out, notebooks)
    assert not out.exists()  # every page is checked before any is written


def test_publish_refuses_a_missing_page_and_the_command_exits_2(repo, capsys):
    notebooks, built, out = repo
    (built / "02_b.ipynb").unlink()
    with pytest.raises(TeachPageError, match="run `make reproduce PROFILE=teach` first"):
        publish(built, out, notebooks)
    assert pipeline.main(["publish-teach", "--from", str(built), "--out", str(out)]) == 2
    assert "error:" in capsys.readouterr().err


def test_the_committed_teach_pages_are_the_teach_runs_of_clean_code():
    for stem in teach_notebooks():
        path = TEACH_PAGES_DIR / f"{stem}.ipynb"
        assert path.is_file(), f"{path} is missing: make reproduce PROFILE=teach, then make publish-teach"
        page = json.loads(path.read_text())
        stamp = page_stamp(page)
        assert stamp["profile"] == "teach" and not stamp["code"].endswith("+dirty")
        assert "Trained small while you watch" in page["cells"][0]["source"]


@pytest.mark.parametrize("page", sorted(EXECUTED_DIR.glob("[0-9][0-9]_*.ipynb"))
                         + sorted(TEACH_PAGES_DIR.glob("[0-9][0-9]_*.ipynb")), ids=lambda p: p.parent.name + "/" + p.stem)
def test_every_committed_executed_notebook_runs_its_sources_code(page: Path):
    source = NOTEBOOKS_DIR / f"{page.stem}.py"
    assert source.is_file(), f"{page} has no source {source}"
    stale = stale_code_cells(json.loads(page.read_text()), source)
    assert not stale, (f"{page}: code cells {stale} differ from {source}: rerun it (make reproduce ONLY={page.stem[:2]}"
                       + (" PROFILE=teach, then make publish-teach)" if page.parent == TEACH_PAGES_DIR else ")"))


def test_a_changed_source_is_found_stale(tmp_path):
    source = tmp_path / "01_a.py"
    source.write_text("# %%\nx = 1\n\n# %%\ny = 2\n")
    executed = {"cells": [{"cell_type": "code", "source": "x = 1", "metadata": {}},
                          {"cell_type": "code", "source": "# Parameters\nprofile = 'full'",
                           "metadata": {"tags": ["injected-parameters"]}},
                          {"cell_type": "markdown", "source": "rewritten links", "metadata": {}},
                          {"cell_type": "code", "source": "y = 2", "metadata": {}}]}
    assert stale_code_cells(executed, source) == []
    source.write_text("# %%\nx = 1\n\n# %%\ny = 3\n")
    assert stale_code_cells(executed, source) == [1]
    source.write_text("# %%\nx = 1\n")
    assert stale_code_cells(executed, source) == [1]
