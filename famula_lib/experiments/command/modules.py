"""The module commands as subcommands of the one command line: ``python -m famula_lib <name> ARGS`` runs the
``main(ARGS)`` of the module whose own command (``python -m famula_lib.<module> ARGS``, kept as it was) it is. Each
is imported only when its command runs (some import Optuna, Stable-Baselines3 or matplotlib).

The notebook runner and the site (``famula_lib/artifact/``) keep their own commands: the experiments never import
``artifact/``.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

__all__ = ["MODULE_COMMANDS", "run_module_command"]


def _provenance(argv: Sequence[str]) -> int:
    from famula_lib.experiments.runs.provenance import main  # lazy: a command's module, when it runs

    return main(argv)


def _migrate_specs(argv: Sequence[str]) -> int:
    from famula_lib.experiments.command.migrate_specs import main  # lazy: a command's module, when it runs

    return main(argv)


def _learnability(argv: Sequence[str]) -> int:
    from famula_lib.experiments.studies.learnability import main  # lazy: a command's module, when it runs

    return main(argv)


def _search(argv: Sequence[str]) -> int:
    from famula_lib.experiments.studies.search import main  # lazy: a command's module, when it runs

    return main(argv)


def _optuna(argv: Sequence[str]) -> int:
    from famula_lib.experiments.studies.optuna_search import main  # lazy: a command's module, when it runs

    return main(list(argv))


def _paper_scale(argv: Sequence[str]) -> int:
    from famula_lib.experiments.studies.paper_scale import main  # lazy: a command's module, when it runs

    return main(argv)


def _reference_run(argv: Sequence[str]) -> int:
    from famula_lib.experiments.studies.reference_run import main  # lazy: a command's module, when it runs

    return main(argv)


def _sb3(argv: Sequence[str]) -> int:
    from famula_lib.experiments.studies.sb3_baseline import main  # lazy: a command's module, when it runs

    return main(list(argv))


def _score_reading(argv: Sequence[str]) -> int:
    from famula_lib.experiments.studies.score_reading import main  # lazy: a command's module, when it runs

    return main(list(argv))


def _trained_agent(argv: Sequence[str]) -> int:
    from famula_lib.experiments.studies.trained_agent import main  # lazy: a command's module, when it runs

    return main(list(argv))


def _answer(argv: Sequence[str]) -> int:
    from famula_lib.experiments.paper.answer import main  # lazy: a command's module, when it runs

    return main(list(argv))


def _familiarised(argv: Sequence[str]) -> int:
    from famula_lib.experiments.beyond.familiarised import main  # lazy: a command's module, when it runs

    return main(argv)


def _transfer(argv: Sequence[str]) -> int:
    from famula_lib.experiments.beyond.transfer import main  # lazy: a command's module, when it runs

    return main(argv)


def _set_the_clock(argv: Sequence[str]) -> int:
    from famula_lib.world.set_the_clock import main  # lazy: a command's module, when it runs

    return main(argv)


MODULE_COMMANDS: dict[str, tuple[Callable[[Sequence[str]], int], str]] = {
    "provenance": (_provenance, "the behaviour fingerprint; --check every record against the code (runs/provenance)"),
    "migrate-specs": (_migrate_specs, "give every record its whole run spec in meta.json (command/migrate_specs)"),
    "learnability": (_learnability, "the learnability map: run, read, decide (studies/learnability)"),
    "search": (_search, "the randomized grid search (studies/search)"),
    "optuna": (_optuna, "Optuna over the learner's open choices (studies/optuna_search)"),
    "paper-scale": (_paper_scale, "Table I at 25 runs, replay 100,000, and the memory axis (studies/paper_scale)"),
    "reference-run": (_reference_run, "the readable learner on the clock table (studies/reference_run)"),
    "sb3": (_sb3, "Stable-Baselines3's DQN on the same env (studies/sb3_baseline)"),
    "score-reading": (_score_reading, "the trained networks played in the four modes (studies/score_reading)"),
    "trained-agent": (_trained_agent, "a trained agent exported and played as a GIF (studies/trained_agent)"),
    "answer": (_answer, "the answer screen (paper/answer)"),
    "familiarised": (_familiarised, "the familiarised networks of issue 'set the clock' (beyond/familiarised)"),
    "transfer": (_transfer, "the transfer experiment of issue 'set the clock' (beyond/transfer)"),
    "set-the-clock": (_set_the_clock, "famula/SetTheClock-v0's scripted controller (world/set_the_clock)"),
}
"""Subcommand name -> (the module's ``main``, one line of help)."""


def run_module_command(name: str, argv: Sequence[str]) -> int:
    """Run the module command ``name`` with the arguments ``argv``; an unknown name lists the valid ones."""
    try:
        command, _ = MODULE_COMMANDS[name]
    except KeyError:
        raise ValueError(f"unknown command {name!r}; the module commands are {sorted(MODULE_COMMANDS)}") from None
    return command(list(argv))
