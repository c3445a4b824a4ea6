"""Provenance by behaviour: the fingerprint follows what the code computes; every committed record is current."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np

from famula_lib.experiments.registry.worlds import get_world
from famula_lib.experiments.runs import provenance as pv

RESULTS = Path(__file__).resolve().parents[1] / "results"


def test_every_committed_record_is_current():
    folders = pv.record_folders(RESULTS)
    assert len(folders) >= 30  # full (8), sensitivity (14), search (8), and whatever the map added
    assert pv.check_results(RESULTS) == {}


def test_the_fingerprint_is_deterministic_and_per_world():
    a = pv.parts_for_world("plausible")
    assert set(a) == {"world:plausible", "learner", "trainer"}
    assert pv._world_values(get_world("plausible").params) == list(a["world:plausible"]["values"])
    assert a["world:plausible"]["digest"] != pv.parts_for_world("drive_50mN")["world:drive_50mN"]["digest"]


def test_a_change_of_behaviour_is_detected_and_a_rounding_is_not():
    current = pv.parts_for_world("plausible")
    changed = json.loads(json.dumps(current))
    values = get_world("plausible").params
    changed["world:plausible"] = pv._part(pv._world_values(replace(values, contact_friction=0.41)))
    assert pv.parts_match(changed, current) == ["world:plausible"]
    rounded = json.loads(json.dumps(current))
    v = np.asarray(rounded["learner"]["values"]) * (1 + 1e-7)
    rounded["learner"] = {"digest": "other", "values": v.tolist()}
    assert pv.parts_match(rounded, current) == []
    assert pv.parts_match({}, current) == sorted(current, key=list(current).index)


def test_a_stale_record_is_reported(tmp_path):
    folder = tmp_path / "full" / "goal"
    folder.mkdir(parents=True)
    (folder / "records.npz").write_bytes(b"")
    meta = {"world": "plausible", "behaviour": {"learner": {"digest": "x", "values": [1.0]}}}
    (folder / "meta.json").write_text(json.dumps(meta))
    problems = pv.check_results(tmp_path)
    assert list(problems) == [folder] and set(problems[folder]) == {"world:plausible", "learner", "trainer"}
    assert pv.main(["--check", str(tmp_path)]) == 1
