"""Notebook 04's measurements of a world of the learnability map: Section II's properties (the law of the lever,
coasting) and its reference policies' scores (uniformly random, scripted), measured as notebook 01 measures them, and
written to ``results/learnability/world_checks.json`` and read back, so that ``paper_results.md``'s map shows them.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from pathlib import Path

from famula_lib.experiments.registry.worlds import get_world
from famula_lib.experiments.runs.records import RESULTS_DIR, write_text_atomically
from famula_lib.experiments.runs.training_path import code_version
from famula_lib.world.policies import RandomPolicy, ScriptedPolicy, evaluate_policy
from famula_lib.world.properties import coast_down_steps, impulse_threshold

__all__ = ["WorldChecks", "load_checks", "save_checks", "world_checks"]


@dataclass(frozen=True)
class WorldChecks:
    """Section II's properties measured in one world, as notebook 01 measures them, and its reference policies."""

    world: str
    force_mn: float
    top_speed: float  # m/s
    lever_ratio: float  # smallest starting impulse at the middle / at the outer end of the long hand (> 1: the lever)
    coast_steps: int  # time-steps the long hand keeps moving after being set turning at 3 rad/s
    random: float  # mean score of the uniformly random policy, %
    scripted: float  # mean score of the scripted policy (reads the true state), %

    @property
    def lever_holds(self) -> bool:
        return self.lever_ratio > 1.5

    @property
    def coasts(self) -> bool:
        return self.coast_steps >= 3


def world_checks(world: str, episodes: int = 4, seed: int = 100, steps: int = 1500) -> WorldChecks:
    """Measure one world: the law of the lever and coasting (notebook 01's measurements), and the random and scripted
    policies' scores over ``episodes`` episodes from seeds ``seed, seed + 1, ...``."""
    params = get_world(world).params
    ratio = impulse_threshold(0.5, 0, params) / impulse_threshold(1.0, 0, params)
    coast = coast_down_steps(3.0, 0, params)
    rnd = evaluate_policy(RandomPolicy, episodes, seed, steps, params=params)
    scr = evaluate_policy(lambda s: ScriptedPolicy(), episodes, seed, steps, params=params)
    return WorldChecks(world, params.fingertip_force * 1000, params.top_speed, float(ratio), int(coast),
                       float(rnd.mean()), float(scr.mean()))


CHECKS_FILE = "world_checks.json"  # under results/learnability/: notebook 04's measurements at the full profile


def _checks_path(out: Path | None) -> Path:
    return (out if out is not None else RESULTS_DIR) / "learnability" / CHECKS_FILE


def save_checks(checks: dict[str, WorldChecks], episodes: int, seed: int, steps: int, out: Path | None = None) -> Path:
    """Write notebook 04's measurements of every point (``results/learnability/world_checks.json``), so that
    ``paper_results.md``'s map (notebook 08, which runs after 04 and reads them back) shows the scripted policy's
    score too."""
    path = _checks_path(out)
    path.parent.mkdir(parents=True, exist_ok=True)
    data = {"episodes": episodes, "seed": seed, "steps": steps, "git_commit": code_version(),
            "checks": {w: asdict(c) for w, c in checks.items()}}
    write_text_atomically(path, json.dumps(data, indent=1) + "\n")
    return path


def load_checks(out: Path | None = None) -> tuple[dict[str, WorldChecks], dict] | None:
    """``(checks, how)`` as :func:`save_checks` wrote them (``how``: episodes, seed, steps, git_commit), or None."""
    path = _checks_path(out)
    if not path.exists():
        return None
    data = json.loads(path.read_text())
    checks = {w: WorldChecks(**c) for w, c in data.pop("checks").items()}
    return checks, data
