"""Settings and protocols of Section V: what to train, and how much of it.

A *profile* names the size of a protocol. It is data, not a code path: every notebook and command takes a profile
name and reads its sizes from :data:`PROFILES`.

* ``smoke``: seconds; what the tests and nbval run.
* ``quick``: minutes; the notebooks' defaults for reading and teaching.
* ``full``: the paper's protocol, "each experiment 25 times", "100 episodes", "1500 time-steps".
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["PROFILES", "Protocol", "get_protocol"]


@dataclass(frozen=True)
class Protocol:
    """How much to run: runs (independent seeds) x episodes x steps per episode, and the calibration's size."""

    name: str
    runs: int  # independent training runs per setting (the paper: 25)
    episodes: int  # training episodes per run (the paper: 100)
    steps_per_episode: int  # time-steps per episode (the paper: 1500)
    calibration_episodes: int  # episodes of the random and scripted reference policies (notebook 01)

    def __post_init__(self) -> None:
        for name in ("runs", "episodes", "steps_per_episode", "calibration_episodes"):
            value = getattr(self, name)
            if not isinstance(value, int) or isinstance(value, bool) or value < 1:
                raise ValueError(f"Protocol.{name} must be an integer >= 1, got {value!r}")


PROFILES: dict[str, Protocol] = {
    "smoke": Protocol("smoke", runs=2, episodes=2, steps_per_episode=100, calibration_episodes=2),
    "quick": Protocol("quick", runs=5, episodes=10, steps_per_episode=1500, calibration_episodes=5),
    "full": Protocol("full", runs=25, episodes=100, steps_per_episode=1500, calibration_episodes=25),
}


def get_protocol(profile: str) -> Protocol:
    """The protocol of a profile name; an unknown name lists the valid ones."""
    try:
        return PROFILES[profile]
    except KeyError:
        raise ValueError(f"unknown profile {profile!r}; valid profiles are {sorted(PROFILES)}") from None
