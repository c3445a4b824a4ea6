"""Issue "trust" ("Is it our code?"): the pre-registered protocol, fixed before any of its records existed.

A trusted DQN (Stable-Baselines3's, :mod:`famula_lib.experiments.studies.sb3_baseline`) beats our learner with the
same memory in ``drive_50mN``. Three things tell whether that gap is our code's or the paper's method's:

1. **Our learner as SB3's DQN** (:data:`SB3_EQUIVALENT`): our batched learner with SB3's configuration as our SB3
   baseline sets it (``sb3_baseline.sb3_options``: replay 100,000, batch 32, Adam 1e-3, gamma 0.99, the target copied
   every 1000 steps, learning from step 100, one update per step, epsilon 1 -> 0.01 linearly over 10 of 100
   episodes, Huber loss with delta 1) and SB3's own fixed choices that ours had otherwise: the plain DQN target
   (eq. 4), the whole gradient clipped at norm 10, the raw distances as input (no normalisation), no regulariser.
   Ten runs beside SB3 at ten runs (its five committed runs, seeds 500-504, and five more on seeds 505-509), judged
   by :func:`famula_lib.experiments.reading.trust_rules.equivalence_verdict`.
2. **The ladder** (:data:`LADDER`): from that configuration to the paper's best configuration as Table I runs it,
   one open choice at a time, in this order, fixed first: the target (eq. 4 -> eq. 5), the clipping (norm 10 ->
   none), the input normalisation (raw -> eq. 8's per-batch), L1 (none -> lambda 0.1), the exploration
   (epsilon-greedy -> Boltzmann, eq. 10). Rungs 0-3 are new records; rung 4 is Table I's epsilon-greedy setting and
   rung 5 its best setting, both at replay 100,000: their runs 0-9 (seed 0, the same runs a 10-run record of the
   same setting and seed holds, since a run's record does not depend on its batch) are read from Table I's 25-run
   records. Read by :func:`famula_lib.experiments.reading.trust_rules.ladder_reading`.
3. **The rival explanation** of the score reading (:data:`RIVAL_MODES`): two more modes of
   :mod:`famula_lib.experiments.studies.score_reading`, on the best setting's final networks of Table I's runs 8-24
   (retrained bit for bit, issue "set the clock") at replay 100,000 and at 1500, read by
   :func:`famula_lib.experiments.reading.trust_rules.rival_reading`.

Every rung: world ``drive_50mN``, seed 0 (Table I's), 10 runs x 100 episodes x 1500 steps (profile ``trust``), one
greedy evaluation episode after each training episode, the compiled update path (as Table I); a run's score is the
mean of its last 10 episodes; the train reading is primary, the greedy reading is shown beside it.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = [
    "LADDER", "PROFILE", "RIVAL_MODES", "RIVAL_RUNS", "RIVAL_VARIANTS", "SB3_EQUIVALENT", "SB3_EXTRA_RUNS", "SB3_RUNS",
    "SEED", "SETTING", "TABLE_I_PROFILE", "WORLD", "Rung", "rung_variants", "trust_commands",
]

WORLD = "drive_50mN"
SEED = 0  # Table I's seed: rungs 4 and 5 are Table I's runs 0-9
PROFILE = "trust"  # 10 runs x 100 episodes x 1500 steps (registry.settings.PROFILES)
TABLE_I_PROFILE = "full"  # where rungs 4 and 5 are read (their first 10 runs)
SETTING = "epsilon_greedy"  # the Table I setting SB3 can express (all three rewards; epsilon-greedy)
SB3_RUNS = 10  # SB3's runs: the committed 0-4 (seeds 500-504) and 5-9 (seeds 505-509)
SB3_EXTRA_RUNS = tuple(range(5, 10))

SB3_EQUIVALENT: dict[str, object] = {
    "replay_capacity": 100_000,  # SB3's buffer_size as the peer ran it
    "target": "dqn",  # SB3 bootstraps with max_a Q_target (eq. 4)
    "max_grad_norm": 10.0,  # SB3's max_grad_norm default
    "input_normalisation": "none",  # SB3's MlpPolicy feeds the raw observation
    "regularisation": "none",  # SB3 has no L1
}
"""Our learner's changes from :data:`SETTING` (whose exploration is already epsilon-greedy) to express SB3's DQN as
our baseline configures it. Everything else is already equal: batch 32, Adam (lr 1e-3, betas and eps torch's
defaults), gamma 0.99, a hard target copy every 1000 steps, learning from step 100, one update per step, epsilon 1
-> 0.01 linearly over the first 10 episodes, Huber (SB3's smooth L1, delta 1), ``nn.Linear``'s default initialisation,
uniform sampling with replacement, a truncated episode's last transition bootstrapped. What cannot agree, and why it
cannot change a score (tests/test_trust.py checks the update itself): the random streams (another seed scheme, the
same distributions); SB3 draws uniformly random actions before step 100 where ours draws epsilon-greedy at epsilon
~1 (0.993 at step 100); SB3 begins updating after step 100, ours at it (one update of 150,000)."""


@dataclass(frozen=True)
class Rung:
    """One configuration of the ladder: a name, what changes from the rung before, whose choice it is, and where its
    records are (a variant of :data:`SETTING` in profile ``trust``, or a Table I setting's first 10 runs)."""

    name: str
    change: str  # what this rung changes from the one before
    source: str  # "paper" (the paper states this choice) or "open" (the paper is silent; ours by default)
    dqn: tuple[tuple[str, object], ...] = ()  # SB3_EQUIVALENT's entries still in force (rungs 0-3)
    table_setting: str | None = None  # rungs 4-5: the Table I setting (at replay 100,000) whose runs 0-9 it is

    @property
    def variant(self) -> str | None:
        """The variant name of :data:`famula_lib.experiments.registry.settings.VARIANTS` (rungs 0-3)."""
        return None if self.table_setting else f"trust_{self.name}"


def _without(*keys: str) -> tuple[tuple[str, object], ...]:
    return tuple((k, v) for k, v in SB3_EQUIVALENT.items() if k not in keys)


LADDER: tuple[Rung, ...] = (
    Rung("sb3", "our learner configured as SB3's DQN", "-", _without()),
    Rung("double", "Double DQN's target (eq. 5) instead of eq. 4", "paper", _without("target")),
    Rung("noclip", "no gradient clipping instead of norm 10", "open", _without("target", "max_grad_norm")),
    Rung("normalised", "per-batch input normalisation (eq. 8) instead of raw distances", "paper",
         _without("target", "max_grad_norm", "input_normalisation")),
    Rung("l1", "L1 regularisation (lambda 0.1) instead of none", "paper", table_setting="epsilon_greedy"),
    Rung("boltzmann", "Boltzmann exploration (eq. 10) instead of epsilon-greedy", "paper",
         table_setting="goal_tutoring_penalty"),
)
"""The ladder, in its fixed order. Rung 3 is Table I's epsilon-greedy setting without L1; rung 4 is that setting;
rung 5 is the paper's best configuration (each at replay 100,000)."""


def rung_variants() -> dict[str, dict]:
    """The variants of rungs 0-3 (``trust_<name>``: :data:`SB3_EQUIVALENT` less what the ladder has undone)."""
    return {r.variant: dict(r.dqn) for r in LADDER if r.variant}


RIVAL_VARIANTS: tuple[str, ...] = ("replay100k", "faithful")
"""The two memories of the rival explanation's modes: the best setting at replay 100,000 and at the paper's 1500."""
RIVAL_RUNS = tuple(range(8, 25))  # Table I's runs 8-24 of the best setting (profile full, seed 0), retrained
RIVAL_MODES: dict[str, str] = {
    "e": "(e) T_end, learning on, the episode's own transitions withheld from the replay (the updates sample only "
         "what was stored before the episode)",
    "f": "(f) T_end, learning off, the weights jolted after every step by Gaussian noise whose standard deviation per "
         "tensor is the root mean square of one real update's change of that tensor, measured in mode (a)",
}
"""The two modes added to (a)-(d) of the score reading: from the same start (the next training episode's reset
seed) and the same kept final checkpoint as (a)-(d)."""


def trust_commands() -> list[list[str]]:
    """The runs of the protocol, in the order they train (``python -m famula_lib plan trust`` prints them): rungs
    0-3 as sweeps (one task of 10 runs each, compiled), then SB3's runs 5-9 (its runs 0-4 are committed)."""
    commands = [["python", "-m", "famula_lib", "sweep", "--profile", PROFILE, "--world", WORLD, "--setting", SETTING,
                 "--variant", r.variant, "--seed", str(SEED), "--compile", "--no-progress"]
                for r in LADDER if r.variant]
    commands.append(["python", "-m", "famula_lib.experiments.studies.sb3_baseline", "--world", WORLD, "--replay",
                     str(SB3_EQUIVALENT["replay_capacity"]), "--runs", str(SB3_RUNS)])
    return commands
