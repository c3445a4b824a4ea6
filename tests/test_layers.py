"""The house's layers, read from the imports: the learner knows no clock; nothing imports upwards."""

from __future__ import annotations

import ast
from pathlib import Path

PKG = Path(__file__).resolve().parents[1] / "famula_lib"


def _imports(path: Path) -> set[str]:
    names = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module:
            names.add(node.module)
            names |= {f"{node.module}.{a.name}" for a in node.names}
    return {n for n in names if n.startswith("famula_lib")}


def _layer_imports(layer: str) -> dict[str, set[str]]:
    return {str(p.relative_to(PKG)): _imports(p) for p in sorted((PKG / layer).glob("*.py"))}


def test_the_learner_imports_nothing_from_the_world_or_above():
    found = _layer_imports("learner")
    assert len(found) >= 5  # the learner's modules exist and were read
    bad = {m: sorted(i for i in imps if i.startswith(("famula_lib.world", "famula_lib.experiments",
                                                      "famula_lib.artifact")))
           for m, imps in found.items()}
    assert not any(bad.values()), bad


def test_the_world_imports_nothing_from_the_learner_or_above():
    found = _layer_imports("world")
    bad = {m: sorted(i for i in imps if i.startswith(("famula_lib.learner", "famula_lib.experiments",
                                                      "famula_lib.artifact")))
           for m, imps in found.items()}
    assert found and not any(bad.values()), bad


def test_the_check_can_fail(tmp_path):
    module = tmp_path / "m.py"
    module.write_text("from famula_lib.world.env import ClockTableEnv\nimport famula_lib.world.clock\n")
    assert _imports(module) == {"famula_lib.world.env", "famula_lib.world.env.ClockTableEnv",
                                "famula_lib.world.clock"}


def test_import_famula_lib_registers_the_environment():
    import gymnasium as gym

    import famula_lib

    env = gym.make(famula_lib.ENV_ID)
    obs, info = env.reset(seed=0)
    assert obs.shape == (10,) and {"fingertip_position", "near_hand", "area_size"} <= set(info)
