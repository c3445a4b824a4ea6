"""Settings and protocols of Section V: what to train, and how much of it.

A *profile* names the size of a protocol. It is data, not a code path: every notebook and command takes a profile
name and reads its sizes from :data:`PROFILES`.

* ``smoke``: seconds; what the tests and nbval run.
* ``quick``: minutes; the notebooks' defaults for reading and teaching.
* ``full``: the paper's protocol, "each experiment 25 times", "100 episodes", "1500 time-steps".

This module gathers the experiments' public names in one import: the settings and protocols
(:mod:`famula_lib.experiments.settings`), the records and their resumable runs (:mod:`famula_lib.experiments.records`)
and groups of tasks in one batch (:mod:`famula_lib.experiments.groups`).
"""

from famula_lib.experiments.groups import run_group
from famula_lib.experiments.records import (
    CHECKPOINT_DIR,
    RECORD_ARRAYS,
    REPO_ROOT,
    RESULTS_DIR,
    RecordError,
    SettingRecords,
    load_records,
    run_setting,
    setting_dir,
    update_mode,
)
from famula_lib.experiments.settings import (
    BEST,
    PAPER_SETTINGS,
    PROFILES,
    SENSITIVITY_PROFILE,
    SETTINGS,
    TUNED,
    VARIANTS,
    Protocol,
    Setting,
    get_protocol,
    get_setting,
    settings_for,
    variant_setting,
)

__all__ = [
    "BEST", "CHECKPOINT_DIR", "PAPER_SETTINGS", "PROFILES", "RECORD_ARRAYS", "REPO_ROOT", "RESULTS_DIR",
    "SENSITIVITY_PROFILE", "SETTINGS", "TUNED", "VARIANTS", "Protocol", "RecordError", "Setting", "SettingRecords",
    "get_protocol", "get_setting", "load_records", "run_group", "run_setting", "setting_dir", "settings_for",
    "update_mode", "variant_setting",
]
