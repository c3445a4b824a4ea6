"""famula_lib.artifact.pipeline: parameter checks before execution, headless execution, nbval preparation."""

import json
import sys
import textwrap

import nbformat
import pytest

from famula_lib.artifact import pipeline
from famula_lib.artifact.pipeline import NotebookError, ParameterError, ParameterTypeError
from famula_lib.paths import REPO_ROOT

SOURCE = textwrap.dedent(
    """\
    # %% [markdown]
    # # A throwaway notebook

    # %%
    import sys

    from famula_lib.artifact.notebook import check_parameters

    # %% tags=["parameters"]
    profile = "quick"  # the protocol's size
    seed = 0
    rate = 0.5

    # %%
    params = check_parameters(globals(), profile=str, seed=int, rate=float)
    print(f"profile={profile} seed={seed} rate={rate}")
    print(sys.executable)
    """
)


@pytest.fixture(autouse=True)
def no_profile_registry(monkeypatch):
    """These tests are about the pipeline, not about famula_lib.experiments.registry.settings's profiles."""
    monkeypatch.setattr(pipeline, "known_profiles", lambda: None)


@pytest.fixture
def notebooks(tmp_path):
    directory = tmp_path / "notebooks"
    directory.mkdir()
    (directory / "01_first.py").write_text(SOURCE)
    (directory / "02_second.py").write_text(SOURCE.replace("A throwaway", "Another"))
    (directory / "helper.py").write_text("x = 1\n")  # not NN_name.py: not a notebook
    return directory


def run(notebooks, tmp_path, **kwargs):
    return pipeline.run(notebooks_dir=notebooks, build_dir=tmp_path / "build", progress_bar=False, **kwargs)


def test_discovery_is_numeric_and_only_selects(notebooks):
    (notebooks / "10_last.py").write_text(SOURCE)
    assert [p.name for p in pipeline.discover_notebooks(notebooks)] == ["01_first.py", "02_second.py", "10_last.py"]
    assert [p.name for p in pipeline.discover_notebooks(notebooks, ["02"])] == ["02_second.py"]
    assert [p.name for p in pipeline.discover_notebooks(notebooks, ["01_first"])] == ["01_first.py"]
    with pytest.raises(NotebookError, match="'07'.*01_first, 02_second, 10_last"):
        pipeline.discover_notebooks(notebooks, ["07"])


def test_declared_parameters_and_their_types(notebooks, tmp_path):
    ipynb = pipeline.convert(notebooks / "01_first.py", tmp_path / "01_first.ipynb")
    declared = pipeline.declared_parameters(ipynb)
    assert {name: d.type_name for name, d in declared.items()} == {"profile": "str", "seed": "int", "rate": "float"}
    assert declared["profile"].default == '"quick"'


def test_unknown_parameter_is_refused_before_anything_runs(notebooks, tmp_path):
    with pytest.raises(ParameterError, match=r"unknown parameter 'sed'.*profile: str.*seed: int.*rate: float"):
        run(notebooks, tmp_path, profile="smoke", parameters={"sed": 3})
    assert not (notebooks / "executed").exists()
    assert not list((tmp_path / "build" / "papermill").glob("*.executed.ipynb"))


@pytest.mark.parametrize(
    ("name", "value", "message"),
    [
        ("seed", True, "'seed' must be int.*got bool True"),
        ("seed", 1.5, "'seed' must be int.*got float"),
        ("rate", "fast", "'rate' must be float.*got str"),
        ("profile", 3, "profile must be a str"),
    ],
)
def test_ill_typed_parameter_is_refused(notebooks, tmp_path, name, value, message):
    kwargs = {"profile": value} if name == "profile" else {"parameters": {name: value}}
    with pytest.raises(ParameterTypeError, match=message):
        run(notebooks, tmp_path, **kwargs)
    assert not (notebooks / "executed").exists()


def test_a_notebook_without_the_parameter_stops_all_of_them(notebooks, tmp_path):
    (notebooks / "03_third.py").write_text(SOURCE.replace("seed = 0\n", ""))
    with pytest.raises(ParameterError, match="03_third.py: unknown parameter 'seed'"):
        run(notebooks, tmp_path, parameters={"seed": 1})
    assert not (notebooks / "executed").exists()


def test_unknown_profile_is_refused(notebooks, tmp_path, monkeypatch):
    from famula_lib.artifact import parameters

    monkeypatch.setattr(parameters, "known_profiles", lambda: ("smoke", "quick", "full"))  # where it is called
    with pytest.raises(ParameterError, match="unknown profile 'fast'; valid profiles: smoke, quick, full$"):
        run(notebooks, tmp_path, profile="fast")
    with pytest.raises(ParameterError, match="unknown profile 'fast'"):
        pipeline.nbval_prepare("fast", notebooks_dir=notebooks, out_dir=tmp_path / "nbval")


def test_parse_value():
    assert pipeline.parse_value("3") == 3
    assert pipeline.parse_value("0.5") == 0.5
    assert pipeline.parse_value("True") is True
    assert pipeline.parse_value("smoke") == "smoke"


def test_run_executes_into_executed_and_leaves_the_source_alone(notebooks, tmp_path):
    before = (notebooks / "01_first.py").read_bytes()
    done = run(notebooks, tmp_path, profile="smoke", parameters={"seed": 7, "rate": 2}, only=["01"])
    # a smaller profile than full: its own folder under build/, never the committed notebooks/executed/
    assert done == [tmp_path / "build" / "executed" / "smoke" / "01_first.ipynb"]
    assert (notebooks / "01_first.py").read_bytes() == before
    assert sorted(p.name for p in notebooks.iterdir()) == ["01_first.py", "02_second.py", "helper.py"]

    nb = nbformat.read(done[0], as_version=4)
    text = "".join(out.get("text", "") for cell in nb.cells if cell.cell_type == "code" for out in cell.outputs)
    assert "profile=smoke seed=7 rate=2" in text
    assert sys.executable in text  # the python3 kernel is this environment's python
    assert nb.metadata.papermill.parameters == {"profile": "smoke", "seed": 7, "rate": 2}
    assert "jupytext" not in nb.metadata


def test_failed_notebook_keeps_the_previous_executed_copy(notebooks, tmp_path):
    executed = notebooks / "executed"
    executed.mkdir()
    (executed / "01_first.ipynb").write_text("previous")
    (notebooks / "01_first.py").write_text(SOURCE + '\n# %%\nraise RuntimeError("boom")\n')
    with pytest.raises(NotebookError, match="(?s)01_first.py failed.*boom"):
        run(notebooks, tmp_path, only=["01"])
    assert (executed / "01_first.ipynb").read_text() == "previous"
    assert (tmp_path / "build" / "papermill" / "01_first.executed.ipynb").exists()


def test_nbval_prepare_sets_the_profile_literal(notebooks, tmp_path):
    out = tmp_path / "nbval"
    out.mkdir()
    (out / "99_stale.ipynb").write_text("{}")
    before = (notebooks / "01_first.py").read_bytes()
    paths = pipeline.nbval_prepare("smoke", notebooks_dir=notebooks, out_dir=out)
    assert [p.name for p in paths] == ["01_first.ipynb", "02_second.ipynb"]
    assert sorted(p.name for p in out.iterdir()) == ["01_first.ipynb", "02_second.ipynb"]
    assert (notebooks / "01_first.py").read_bytes() == before

    nb = json.loads(paths[0].read_text())
    cell = next(c for c in nb["cells"] if "parameters" in c["metadata"].get("tags", []))
    assert "".join(cell["source"]) == "profile = 'smoke'  # the protocol's size\nseed = 0\nrate = 0.5"
    assert pipeline.declared_parameters(paths[0])["profile"].default == "'smoke'"


def test_nbval_prepare_refuses_a_bad_parameter(notebooks, tmp_path):
    with pytest.raises(ParameterError, match="does not assign 'sed'; it declares: profile, seed, rate"):
        pipeline.nbval_prepare("smoke", {"sed": 1}, notebooks_dir=notebooks, out_dir=tmp_path / "nbval")
    with pytest.raises(ParameterTypeError, match="'seed' must be int"):
        pipeline.nbval_prepare("smoke", {"seed": "x"}, notebooks_dir=notebooks, out_dir=tmp_path / "nbval")
    assert not (tmp_path / "nbval").exists()


def test_command_line_refuses_with_exit_status_2(notebooks, tmp_path, capsys):
    status = pipeline.main(
        ["run", "--notebooks-dir", str(notebooks), "--build-dir", str(tmp_path / "b"), "-p", "sed", "1"]
    )
    assert status == 2
    assert "unknown parameter 'sed'" in capsys.readouterr().err


# ---------------------------------------------------------------------------------------------------------------------
# Where executed notebooks go: the committed notebooks/executed/ only for the full profile


def test_only_the_full_profile_writes_the_committed_executed_notebooks(tmp_path):
    nbs, build = tmp_path / "notebooks", tmp_path / "build"
    assert pipeline.executed_dir_for("full", nbs, build) == nbs / "executed"
    assert pipeline.executed_dir_for(None, nbs, build) == nbs / "executed"  # a notebook that takes no profile
    for profile in ("quick", "smoke", "sensitivity"):
        assert pipeline.executed_dir_for(profile, nbs, build) == build / "executed" / profile
    assert pipeline.executed_dir_for("quick") == pipeline.BUILD_DIR / "executed" / "quick"
    assert pipeline.executed_dir_for("full") == pipeline.EXECUTED_DIR
    with pytest.raises(ParameterError, match="cannot name a folder"):
        pipeline.executed_dir_for("../full", nbs, build)


def test_the_profile_is_the_given_one_else_the_declared_default(notebooks, tmp_path):
    ipynb = pipeline.convert(notebooks / "01_first.py", tmp_path / "01_first.ipynb")
    assert pipeline.notebook_profile(ipynb, {}) == "quick"  # SOURCE declares profile = "quick"
    assert pipeline.notebook_profile(ipynb, {"profile": "full"}) == "full"
    bare = notebooks / "05_bare.py"
    bare.write_text(SOURCE.replace('profile = "quick"  # the protocol\'s size\n', ""))
    assert pipeline.notebook_profile(pipeline.convert(bare, tmp_path / "05_bare.ipynb"), {}) is None


def test_a_quick_run_without_a_profile_argument_leaves_the_committed_copies_alone(notebooks, tmp_path, monkeypatch):
    """The path decision of run() (papermill stubbed out: nothing executes): the notebooks' default profile is quick,
    so their executed copies go to build/executed/quick/ and the committed copy is untouched."""
    import papermill

    committed = notebooks / "executed" / "01_first.ipynb"
    committed.parent.mkdir()
    committed.write_text("the full reproduction")

    def fake_execute(input_path, output_path, **kwargs):
        nb = nbformat.read(input_path, as_version=4)
        nb.metadata["papermill"] = {"parameters": kwargs["parameters"]}
        nbformat.write(nb, output_path)

    monkeypatch.setattr(papermill, "execute_notebook", fake_execute)
    done = run(notebooks, tmp_path)
    assert done == [tmp_path / "build" / "executed" / "quick" / f"{n}.ipynb" for n in ("01_first", "02_second")]
    assert committed.read_text() == "the full reproduction"
    done = run(notebooks, tmp_path, profile="full", only=["01"])
    assert done == [committed]
    assert nbformat.read(committed, as_version=4).metadata.papermill.output_path.endswith("executed/01_first.ipynb")
    explicit = tmp_path / "elsewhere"
    assert run(notebooks, tmp_path, profile="smoke", only=["02"], executed_dir=explicit) == [explicit / "02_second.ipynb"]


def test_relative_links_resolve_from_the_executed_copy(tmp_path):
    nb = nbformat.v4.new_notebook()
    nb.cells = [
        nbformat.v4.new_markdown_cell(
            "See [results](../paper_results.md), [03](03_q_network.py#q-values), ![fig](../figures/fig2_scene.png),"
            ' <img src="../figures/lever.png">, [web](https://example.org/a.md), [here](#section), [abs](/x.md),'
            " [08](08_learnability.ipynb)."
        ),
        nbformat.v4.new_code_cell("x = '[not](a_link.md)'"),
    ]
    nbs = tmp_path / "notebooks"
    assert pipeline.relink_markdown(nb, nbs, nbs / "executed") == 4
    assert nb.cells[0].source == (
        "See [results](../../paper_results.md), [03](../03_q_network.py#q-values), "
        '![fig](../../figures/fig2_scene.png), <img src="../../figures/lever.png">, [web](https://example.org/a.md), '
        "[here](#section), [abs](/x.md), [08](08_learnability.ipynb)."  # the executed sibling: kept
    )
    assert nb.cells[1].source == "x = '[not](a_link.md)'"
    deeper = nbformat.v4.new_notebook(cells=[nbformat.v4.new_markdown_cell("[r](../paper_results.md)")])
    pipeline.relink_markdown(deeper, nbs, tmp_path / "build" / "executed" / "quick")
    assert deeper.cells[0].source == "[r](../../../paper_results.md)"
    same = nbformat.v4.new_notebook(cells=[nbformat.v4.new_markdown_cell("[r](../paper_results.md)")])
    assert pipeline.relink_markdown(same, nbs, nbs) == 0


CHECKED = SOURCE + textwrap.dedent(
    """\

    # %%
    # NBVAL_CHECK_OUTPUT
    print(sum(range(10)))
    """
)


def _executed_copy(notebooks, tmp_path, printed: str, source: str = "print(sum(range(10)))"):
    """A committed executed copy of 01_first whose checked cell printed ``printed`` (made before the mark existed)."""
    executed = notebooks / "executed"
    executed.mkdir(exist_ok=True)
    nb = pipeline.read_source(notebooks / "01_first.py")
    cell = nb.cells[-1]
    cell.source = source
    cell.execution_count = 7
    cell.outputs = [nbformat.v4.new_output("stream", name="stdout", text=printed)]
    nbformat.write(nb, str(executed / "01_first.ipynb"))


def test_nbval_prepare_takes_the_checked_cells_outputs_from_the_executed_copy(notebooks, tmp_path):
    (notebooks / "01_first.py").write_text(CHECKED)
    _executed_copy(notebooks, tmp_path, "45\n")
    paths = pipeline.nbval_prepare("smoke", notebooks_dir=notebooks, out_dir=tmp_path / "nbval", only=["01"])
    nb = nbformat.read(str(paths[0]), as_version=4)
    checked = nb.cells[-1]
    assert checked.outputs[0]["text"] == "45\n" and checked.execution_count == 7
    assert all(not c.get("outputs") for c in nb.cells[:-1] if c.cell_type == "code")  # unmarked cells: no reference


def test_a_checked_cell_missing_from_the_executed_copy_is_refused(notebooks, tmp_path, capsys):
    (notebooks / "01_first.py").write_text(CHECKED)
    with pytest.raises(pipeline.StaleExecutedCopy, match="no executed copy"):
        pipeline.nbval_prepare("smoke", notebooks_dir=notebooks, out_dir=tmp_path / "nbval", only=["01"])
    _executed_copy(notebooks, tmp_path, "45\n", source="print(sum(range(11)))")  # the code changed since
    with pytest.raises(pipeline.StaleExecutedCopy, match="committed reading is stale"):
        pipeline.nbval_prepare("smoke", notebooks_dir=notebooks, out_dir=tmp_path / "nbval", only=["01"])
    assert pipeline.main(["nbval-prepare", "--notebooks-dir", str(notebooks), "--out-dir", str(tmp_path / "nb2"),
                          "--only", "01"]) == 2
    assert "stale" in capsys.readouterr().err


@pytest.mark.parametrize("printed, passes", [("45\n", True), ("46\n", False)])
def test_nbval_compares_the_checked_cell(notebooks, tmp_path, printed, passes):
    """End to end: nbval (as `make test` runs it) passes when today's code prints the committed output again and
    fails when it does not."""
    import subprocess

    (notebooks / "01_first.py").write_text(CHECKED)
    _executed_copy(notebooks, tmp_path, printed)
    paths = pipeline.nbval_prepare("smoke", notebooks_dir=notebooks, out_dir=tmp_path / "nbval", only=["01"])
    cfg = REPO_ROOT / "tests" / "nbval_sanitize.cfg"
    proc = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "--nbval-lax",
                           "--nbval-current-env", "--nbval-sanitize-with", str(cfg), str(paths[0])],
                          capture_output=True, text=True, cwd=tmp_path, check=False)
    assert (proc.returncode == 0) == passes, proc.stdout[-2000:]
    if not passes:
        assert "Cell outputs differ" in proc.stdout
