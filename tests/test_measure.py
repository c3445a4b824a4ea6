"""famula_lib.artifact.measure: a notebook's authored words, output words and tables, as the course's sizes are
reported (issue "course")."""

import json

from famula_lib.artifact.measure import measure_dir, measure_notebook, size_table


def _nb(tmp_path, name="01_x.ipynb"):
    cells = [
        {"cell_type": "markdown", "metadata": {}, "source": "# Title\n\nTwo words.\n\n| a | b |\n|---|---|\n| 1 | 2 |"},
        {"cell_type": "code", "metadata": {}, "execution_count": 1, "source": "x", "outputs": [
            {"output_type": "stream", "name": "stdout", "text": "printed three words\n"},
            {"output_type": "display_data", "metadata": {},
             "data": {"text/markdown": "| c | d |\n|---|---|\n| 3 | 4 |\n\nshown words", "text/plain": "<Markdown>"}},
            {"output_type": "display_data", "metadata": {}, "data": {"image/png": "AAAA", "text/plain": "<Figure>"}},
        ]},
    ]
    path = tmp_path / name
    path.write_text(json.dumps({"nbformat": 4, "nbformat_minor": 5, "metadata": {}, "cells": cells}))
    return path


def test_a_notebook_is_measured_by_its_words_and_tables(tmp_path):
    size = measure_notebook(_nb(tmp_path))
    assert size.name == "01_x" and size.tables == 2
    assert size.authored_words == 3 + 4  # "Title", "Two", "words." and the table's four cells
    assert size.output_words == 3 + 4 + 2  # the stream, the shown table's cells and "shown words"; no figure text


def test_a_folder_is_one_row_per_notebook(tmp_path):
    _nb(tmp_path, "02_y.ipynb")
    _nb(tmp_path, "01_x.ipynb")
    (tmp_path / "notes.ipynb").write_text("{}")  # not a numbered notebook
    sizes = measure_dir(tmp_path)
    assert [s.name for s in sizes] == ["01_x", "02_y"]
    assert size_table(sizes).splitlines()[2] == "| 01_x | 7 | 9 | 2 |"
