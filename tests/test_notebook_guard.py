"""famula_lib.artifact.notebook.check_parameters: the notebooks' own guard against unknown and ill-typed parameters."""

import math
import sys

import pytest

from famula_lib.artifact.notebook import check_parameters


def kernel_namespace(**values):
    """What a kernel's globals() holds right after the parameters cell (and papermill's injected cell)."""
    ns = {
        "__name__": "__main__",
        "__builtins__": __builtins__,
        "_": "",
        "_i1": "import math",
        "_oh": {},
        "In": [""],
        "Out": {},
        "get_ipython": lambda: None,
        "exit": object(),
        "quit": object(),
        "open": open,
        "math": math,  # imports: a module, a function, a class
        "sys": sys,
        "check_parameters": check_parameters,
        "Path": __import__("pathlib").Path,
    }
    ns.update(values)
    return ns


def test_good_parameters_pass_and_are_returned():
    ns = kernel_namespace(profile="quick", seed=3, rate=0.5)
    assert check_parameters(ns, profile=str, seed=int, rate=float) == {"profile": "quick", "seed": 3, "rate": 0.5}


def test_unknown_injected_parameter_is_named():
    ns = kernel_namespace(profile="quick", seed=3, sed=4)
    with pytest.raises(ValueError, match=r"'sed'.*valid parameters: profile, seed"):
        check_parameters(ns, profile=str, seed=int)


def test_every_unknown_name_is_listed():
    ns = kernel_namespace(profile="quick", a=1, b="x")
    with pytest.raises(ValueError, match=r"'a', 'b'"):
        check_parameters(ns, profile=str)


def test_wrong_type_is_named():
    ns = kernel_namespace(profile=3, seed=0)
    with pytest.raises(TypeError, match=r"'profile' must be str, got int 3"):
        check_parameters(ns, profile=str, seed=int)


def test_bool_is_not_an_int_nor_a_float():
    with pytest.raises(TypeError, match="'seed' must be int, got bool"):
        check_parameters(kernel_namespace(seed=True), seed=int)
    with pytest.raises(TypeError, match="'rate' must be float, got bool"):
        check_parameters(kernel_namespace(rate=False), rate=float)


def test_int_is_a_float_and_comes_back_as_one():
    params = check_parameters(kernel_namespace(rate=1), rate=float)
    assert params == {"rate": 1.0} and isinstance(params["rate"], float)


def test_float_is_not_an_int():
    with pytest.raises(TypeError, match="'seed' must be int, got float"):
        check_parameters(kernel_namespace(seed=1.0), seed=int)


def test_declared_but_undefined_parameter_is_an_error():
    with pytest.raises(ValueError, match="'seed'"):
        check_parameters(kernel_namespace(profile="quick"), profile=str, seed=int)


def test_tuple_of_types_and_none():
    assert check_parameters(kernel_namespace(limit=None), limit=(int, None)) == {"limit": None}
    assert check_parameters(kernel_namespace(limit=5), limit=(int, type(None))) == {"limit": 5}
    with pytest.raises(TypeError, match="'limit' must be int or None"):
        check_parameters(kernel_namespace(limit="5"), limit=(int, None))


def test_a_shadowed_builtin_is_a_parameter_not_a_builtin():
    with pytest.raises(ValueError, match="'max'"):
        check_parameters(kernel_namespace(max=3))


def test_in_a_real_kernel_namespace(tmp_path, monkeypatch):
    """The names IPython itself puts into globals() are not taken for parameters."""
    pytest.importorskip("IPython")
    monkeypatch.setenv("IPYTHONDIR", str(tmp_path / "ipython"))  # its history database goes there
    from IPython.core.interactiveshell import InteractiveShell

    shell = InteractiveShell.instance()
    try:
        shell.run_cell("import math\nfrom famula_lib.artifact.notebook import check_parameters\nprofile = 'smoke'")
        assert check_parameters(shell.user_ns, profile=str) == {"profile": "smoke"}
    finally:
        InteractiveShell.clear_instance()


def test_provenance_names_profile_commit_and_wall_time(capsys):
    from famula_lib.artifact.notebook import code_version, provenance

    line = provenance("smoke")
    assert line.startswith("profile smoke | code ") and "wall time" in line
    assert code_version() in line and capsys.readouterr().out.strip() == line


def test_a_folded_block_opens_by_its_summary_and_keeps_markdown_inside():
    import pytest

    from famula_lib.artifact.notebook import folded

    text = folded("Every reading", "| a |\n|---|\n| 1 |\n")
    assert text == "<details><summary>Every reading</summary>\n\n| a |\n|---|\n| 1 |\n\n</details>"
    with pytest.raises(ValueError, match="summary"):
        folded(" ", "x")
