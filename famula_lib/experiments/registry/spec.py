"""One run specification: :class:`RunSpec`, everything that defines a record -- the world, the task (its reward
signals and rays), the learner's whole :class:`~famula_lib.learner.config.DQNConfig`, the protocol (runs x episodes x
steps), the seed and the name of the variant that made it from a registered setting.

A spec is built once, from the command line or a registry entry (:func:`registered_spec`), and is what the training
path hands on to the trainer (``spec.dqn``); every ``meta.json`` stores it whole (:meth:`RunSpec.to_json`) and the
readers read it back from the record (:meth:`RunSpec.from_json`, ``SettingRecords.spec``). A variant is a named
transform of a spec (:class:`Variant`, :data:`VARIANT_TRANSFORMS`; its changes are the data of
:data:`~famula_lib.experiments.registry.settings.VARIANTS`), and the learner's flags of the command line are generated
from DQNConfig's fields (:func:`add_dqn_flags`, :func:`dqn_changes_from_args`).

A record's identity (its folder, the setting fingerprint that keeps records of different settings apart) is the
:class:`~famula_lib.experiments.registry.settings.Setting` that :meth:`RunSpec.to_setting` gives back: the spec keeps
the setting's changes to ``DQNConfig()`` in the registry's order (``changes``, which the fingerprint hashes) beside the
whole config they made (``dqn``), and refuses changes that do not hold in that config.
"""

from __future__ import annotations

import argparse
import json
from dataclasses import asdict, dataclass, field, fields

from famula_lib.checks import check_int
from famula_lib.experiments.registry.settings import (
    VARIANTS,
    Protocol,
    Setting,
    get_protocol,
    get_setting,
)
from famula_lib.experiments.registry.tasks import KEEP_MOVING, check_task, task_env_factory
from famula_lib.learner.config import INPUT_NORMALISATIONS, LOSSES, REGULARISATIONS, TARGETS, DQNConfig
from famula_lib.learner.exploration import EXPLORATIONS
from famula_lib.learner.network import ACTIVATIONS

__all__ = [
    "FAITHFUL", "FAMULA", "LEARNERS", "VARIANT_TRANSFORMS", "RunSpec", "Variant", "add_dqn_flags",
    "dqn_changes_from_args", "registered_spec", "spec_of_setting", "variant_spec",
]

FAITHFUL = "faithful"
"""The variant that changes nothing: the registered setting itself."""

FAMULA = "famula"
"""Our learner: the Double DQN of Sections III-IV (:mod:`famula_lib.learner`)."""

LEARNERS = (FAMULA, "sb3_dqn")
"""Who can learn from a spec's ``dqn``: ours, or Stable-Baselines3's DQN (the peer of issue "trust")."""


def _field_types() -> dict[str, type]:
    """DQNConfig's field name -> the type of its default (``tuple`` for ``adam_betas``): how a value read back from
    JSON (a list, an int where a float was written as ``10``) is given its Python form again."""
    defaults = DQNConfig()
    return {f.name: type(getattr(defaults, f.name)) for f in fields(DQNConfig)}


def _python_value(name: str, value: object) -> object:
    """A DQNConfig field's value as read from JSON, with its tuple form restored (JSON has only lists)."""
    return tuple(value) if _field_types().get(name) is tuple and isinstance(value, list) else value


def _json_value(value: object) -> object:
    return list(value) if isinstance(value, tuple) else value


@dataclass(frozen=True)
class RunSpec:
    """Everything that defines one record of runs (frozen; JSON round-trippable: ``RunSpec.from_json(s.to_json()) ==
    s``).

    Attributes:
        setting: the registered setting it derives from (``settings_for(world)``'s name, e.g. ``"goal"``), or the
            name of a setting of its own (a search candidate, ``"search_gamma=0.95_..."``).
        variant: the name of the transform applied to the setting (:data:`VARIANT_TRANSFORMS`; ``"faithful"``:
            none), or of changes given on the command line (``"replay_capacity=5000"``).
        world: the registered world (:data:`~famula_lib.experiments.registry.worlds.WORLDS`).
        rewards: the reward signals of the task, in the setting's order (``("goal", "tutoring", "penalty")``).
        n_rays: rays of the distance scan (5: Fig. 3; 10: Fig. 2).
        changes: the setting's changes to ``DQNConfig()`` as (field, value) pairs, in the order the setting
            fingerprint hashes them (the registry's).
        dqn: the learner's whole config, ``DQNConfig().replace(**dict(changes))`` when built (a spec read back keeps
            the config it was run with, whatever DQNConfig's defaults are now; its changes must hold in it);
            ``None`` for the uniformly random policy, which learns nothing.
        protocol: runs (independent seeds) x episodes x steps per episode (a step: one action, ``ClockParams.
            step_duration`` = 0.1 s of the world).
        seed: the record's seed (each run's streams derive from (seed, run)).
        task: what the run learns (:data:`~famula_lib.experiments.registry.tasks.TASKS`; ``"keep_moving"``: the
            paper's task), whose environment :meth:`env_factory` makes.
        learner: who learns from ``dqn`` (:data:`LEARNERS`): ``"famula"``, our Double DQN (Sections III-IV), or
            ``"sb3_dqn"``, Stable-Baselines3's DQN given the values of ``dqn`` it has options for
            (:func:`~famula_lib.experiments.studies.sb3_baseline.sb3_options`).

    ``task`` and ``learner`` are written to JSON only where they are not the default, so a record written before they
    existed reads as the same spec.
    """

    setting: str
    world: str
    protocol: Protocol
    seed: int
    variant: str = FAITHFUL
    rewards: tuple[str, ...] = ("goal", "tutoring", "penalty")
    n_rays: int = 5
    changes: tuple[tuple[str, object], ...] = ()
    dqn: DQNConfig | None = field(default_factory=DQNConfig)
    task: str = KEEP_MOVING
    learner: str = FAMULA

    def __post_init__(self) -> None:
        check_int(self.seed, "RunSpec.seed", 0)
        check_int(self.n_rays, "RunSpec.n_rays", 1)
        for name in ("setting", "world", "variant"):
            if not isinstance(getattr(self, name), str) or not getattr(self, name):
                raise ValueError(f"RunSpec.{name} must be a non-empty string, got {getattr(self, name)!r}")
        if not isinstance(self.protocol, Protocol):
            raise TypeError(f"RunSpec.protocol must be a Protocol, got {self.protocol!r}")
        object.__setattr__(self, "rewards", tuple(self.rewards))
        object.__setattr__(self, "changes", tuple((str(k), v) for k, v in self.changes))
        check_task(self.task, self.rewards)
        if self.learner not in LEARNERS:
            raise ValueError(f"unknown learner {self.learner!r}; valid learners are {list(LEARNERS)}")
        if self.learner != FAMULA and self.dqn is None:
            raise ValueError(f"learner {self.learner!r} needs a dqn config (the random policy is famula's)")
        if self.dqn is not None:
            DQNConfig().replace(**dict(self.changes))  # unknown fields are refused by name
            differ = sorted(k for k, v in self.changes if getattr(self.dqn, k) != v)
            if differ:
                raise ValueError(f"RunSpec {self.name!r}: its changes {dict(self.changes)} are not in its dqn "
                                 f"(fields {differ} differ)")

    @property
    def name(self) -> str:
        """The record's name (its folder under the profile): the setting's, with ``__<variant>`` unless faithful."""
        return self.setting if self.variant == FAITHFUL else f"{self.setting}__{self.variant}"

    @property
    def learns(self) -> bool:
        """Whether a learner trains (``False``: the uniformly random policy)."""
        return self.dqn is not None

    @property
    def profile(self) -> str:
        """The protocol's profile name (the records' folder: ``results/[<world>/]<profile>/<name>``)."""
        return self.protocol.name

    def to_setting(self, label: str | None = None) -> Setting:
        """The :class:`Setting` of this spec: the record's identity (name, setting fingerprint, rewards, rays), the
        same as the registry's for a registered spec (tested). ``label``: the method's name in Table I (default:
        the registry's for a registered setting, else the name)."""
        if label is None:
            label = _registered_label(self.setting, self.world) or self.name
        return Setting(self.name, label, self.rewards, self.changes, self.n_rays, self.learns)

    def fingerprint(self) -> str:
        """The setting fingerprint of the record's identity (:meth:`Setting.fingerprint`)."""
        return self.to_setting().fingerprint()

    def with_changes(self, variant: str, **changes) -> RunSpec:
        """A spec with more DQNConfig ``changes``, named ``variant``: its changes are the setting's merged with
        these and sorted (what :meth:`Setting.with_dqn` does, so the record's fingerprint is the registry's); the
        random policy keeps learning nothing."""
        merged = {**dict(self.changes), **changes}
        dqn = None if self.dqn is None else self.dqn.replace(**changes)
        return RunSpec(self.setting, self.world, self.protocol, self.seed, variant, self.rewards, self.n_rays,
                       tuple(sorted(merged.items())), dqn, self.task, self.learner)

    def run_key(self) -> dict:
        """What makes two specs the same run, however their name is split into setting and variant: the
        :meth:`to_json` data without ``setting`` and ``variant`` (``name`` kept). Two records are of one run exactly
        when their keys are equal."""
        return {k: v for k, v in self.to_json().items() if k not in ("setting", "variant")}

    def env_factory(self, **extra):
        """``() -> env``: the task of this spec (its world, rewards and rays, episodes of the protocol's steps;
        ``extra``: e.g. ``render_mode``), what the trainer is handed
        (:func:`~famula_lib.experiments.registry.tasks.task_env_factory`; the paper's task: a ``ClockTableEnv``)."""
        return task_env_factory(self.task, self.world, self.protocol.steps_per_episode, n_rays=self.n_rays,
                                rewards=self.rewards, **extra)

    def to_json(self) -> dict:
        """The spec as JSON-ready data (tuples as lists); ``name`` is written too, for a reader of the file."""
        return {"setting": self.setting, "variant": self.variant, "name": self.name, "world": self.world,
                "rewards": list(self.rewards), "n_rays": self.n_rays,
                "changes": [[k, _json_value(v)] for k, v in self.changes],
                "dqn": None if self.dqn is None else {k: _json_value(v) for k, v in asdict(self.dqn).items()},
                "protocol": asdict(self.protocol), "seed": self.seed,
                **({"task": self.task} if self.task != KEEP_MOVING else {}),
                **({"learner": self.learner} if self.learner != FAMULA else {})}

    @classmethod
    def from_json(cls, data: dict) -> RunSpec:
        """The spec that :meth:`to_json` wrote (from ``meta.json``'s ``spec``); a malformed one is a ValueError
        that names what is wrong."""
        if not isinstance(data, dict):
            raise ValueError(f"a run spec is a JSON object, got {type(data).__name__}")  # noqa: TRY004 -- malformed data
        try:
            dqn = data["dqn"]
            spec = cls(setting=data["setting"], world=data["world"], protocol=Protocol(**data["protocol"]),
                       seed=data["seed"], variant=data["variant"], rewards=tuple(data["rewards"]),
                       n_rays=data["n_rays"], changes=tuple((k, _python_value(k, v)) for k, v in data["changes"]),
                       dqn=None if dqn is None else DQNConfig(**{k: _python_value(k, v) for k, v in dqn.items()}),
                       task=data.get("task", KEEP_MOVING), learner=data.get("learner", FAMULA))
        except (KeyError, TypeError) as error:
            raise ValueError(f"malformed run spec ({error!r}): {json.dumps(data)[:300]}") from None
        if "name" in data and data["name"] != spec.name:
            raise ValueError(f"run spec names itself {data['name']!r} but its setting and variant make {spec.name!r}")
        return spec


def _registered_label(setting: str, world: str) -> str | None:
    try:
        return get_setting(setting, world).label
    except ValueError:
        return None


def spec_of_setting(setting: Setting, world: str, protocol: Protocol | str, seed: int,
                    variant: str | None = None) -> RunSpec:
    """The spec of a :class:`Setting` object (a registered one, a variant's, or one of its own: a search candidate)
    in ``world`` under ``protocol`` (or a profile name) and ``seed``. ``variant``: the name of the transform that
    made it; by default read from its name (``<setting>__<variant>`` with a registered variant), else faithful."""
    protocol = get_protocol(protocol) if isinstance(protocol, str) else protocol
    base, _, suffix = setting.name.rpartition("__")
    if variant is None:
        variant = suffix if base and suffix in VARIANTS else FAITHFUL
    if variant != FAITHFUL:
        if setting.name != f"{base}__{variant}":
            raise ValueError(f"setting {setting.name!r} is not named as variant {variant!r} of a setting")
    else:
        base = setting.name
    dqn = DQNConfig().replace(**dict(setting.dqn)) if setting.learner else None
    return RunSpec(base, world, protocol, seed, variant, setting.rewards, setting.n_rays, setting.dqn, dqn)


@dataclass(frozen=True)
class Variant:
    """A named transform of a spec: DQNConfig ``changes`` applied on top of the setting's (``faithful``: none)."""

    name: str
    changes: tuple[tuple[str, object], ...]

    def __call__(self, spec: RunSpec) -> RunSpec:
        """``spec`` under this variant (a spec that is already a variant is refused: variants do not stack)."""
        if spec.variant != FAITHFUL:
            raise ValueError(f"{spec.name!r} is already variant {spec.variant!r}; apply {self.name!r} to its setting")
        if not self.changes:
            return spec
        return spec.with_changes(self.name, **dict(self.changes))


VARIANT_TRANSFORMS: dict[str, Variant] = {name: Variant(name, tuple(changes.items())) for name, changes in
                                          VARIANTS.items()}
"""Every registered variant (:data:`~famula_lib.experiments.registry.settings.VARIANTS`) as a transform of a spec."""


def variant_spec(spec: RunSpec, variant: str) -> RunSpec:
    """``spec`` under the registered ``variant``; an unknown name lists the valid ones."""
    try:
        transform = VARIANT_TRANSFORMS[variant]
    except KeyError:
        raise ValueError(f"unknown variant {variant!r}; valid variants are {sorted(VARIANT_TRANSFORMS)}") from None
    return transform(spec)


def registered_spec(setting: str, profile: str, world: str = "plausible", seed: int = 0,
                    variant: str = FAITHFUL, **dqn_changes) -> RunSpec:
    """The spec of a registry entry: the registered ``setting`` of ``world`` under ``profile`` and ``seed``, then
    ``variant``'s transform, then ``dqn_changes`` (the command line's learner flags), which name a variant of their
    own: ``<variant>+<field>=<value>+...`` (``faithful`` left out). Unknown names list the valid ones."""
    check_int(seed, "seed", 0)
    spec = spec_of_setting(get_setting(setting, world), world, get_protocol(profile), seed, FAITHFUL)
    spec = variant_spec(spec, variant)
    if not dqn_changes:
        return spec
    DQNConfig().replace(**dqn_changes)  # unknown fields and bad values are refused here, by name
    named = "+".join([*([variant] if variant != FAITHFUL else []),
                      *(f"{k}={_flag_text(v)}" for k, v in sorted(dqn_changes.items()))])
    return spec.with_changes(named, **dqn_changes)


def _flag_text(value: object) -> str:
    return ",".join(map(str, value)) if isinstance(value, tuple) else str(value)


# --------------------------------------------------------------------------------------------------- the flags
def _choices() -> dict[str, tuple[str, ...]]:
    return {"loss": LOSSES, "target": TARGETS, "exploration": EXPLORATIONS, "regularisation": REGULARISATIONS,
            "activation": ACTIVATIONS, "input_normalisation": INPUT_NORMALISATIONS}


def add_dqn_flags(parser: argparse.ArgumentParser, aliases: dict[str, list[str]] | None = None,
                  title: str = "learner (DQNConfig, famula_lib/learner/config.py)") -> argparse._ArgumentGroup:
    """One flag per field of :class:`DQNConfig`, generated from its fields (``--replay-capacity N``, ``--loss
    {huber,mse}``, ``--adam-betas B1 B2``), each defaulting to ``None`` (unchanged); ``aliases``: more flags of a
    field (``{"replay_capacity": ["--replay"]}``). Read back by :func:`dqn_changes_from_args`."""
    group = parser.add_argument_group(title, "each flag changes one field; unset, the setting's value holds")
    defaults, choices = DQNConfig(), _choices()
    for f in fields(DQNConfig):
        flags = ["--" + f.name.replace("_", "-"), *(aliases or {}).get(f.name, [])]
        default = getattr(defaults, f.name)
        if isinstance(default, tuple):
            group.add_argument(*flags, dest=f.name, type=float, nargs=len(default), default=None,
                               metavar=f.name.upper(), help=f"DQNConfig default {' '.join(map(str, default))}")
        elif f.name in choices:
            group.add_argument(*flags, dest=f.name, choices=choices[f.name], default=None,
                               help=f"DQNConfig default {default}")
        else:
            group.add_argument(*flags, dest=f.name, type=type(default), default=None, metavar="N",
                               help=f"DQNConfig default {default}")
    return group


def dqn_changes_from_args(args: argparse.Namespace) -> dict[str, object]:
    """The DQNConfig fields that :func:`add_dqn_flags`' flags set (tuples restored); ``{}`` when none is given."""
    changes = {f.name: getattr(args, f.name) for f in fields(DQNConfig) if getattr(args, f.name, None) is not None}
    if "adam_betas" in changes:
        changes["adam_betas"] = tuple(changes["adam_betas"])
    return changes
