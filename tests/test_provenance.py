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


def test_the_kept_parts_are_what_the_code_computes_and_only_for_the_same_code(tmp_path, monkeypatch):
    import famula_lib

    calls = []

    def compute():
        calls.append(1)
        return [1.5, 2.0]

    monkeypatch.delenv(pv.CACHE_ENV, raising=False)
    assert pv._kept("learner", compute) == pv._kept("learner", compute) == (1.5, 2.0) and len(calls) == 2  # unset
    monkeypatch.setenv(pv.CACHE_ENV, str(tmp_path / "cache"))
    with monkeypatch.context() as m:  # a source file changed after the import: this process may run other code
        m.setattr(famula_lib, "IMPORTED_AT", 0.0)
        assert pv._kept("learner", compute) == pv._kept("learner", compute) and len(calls) == 4
        assert not (tmp_path / "cache").exists()
    assert pv._kept("learner", lambda: [1.5, 2.0]) == (1.5, 2.0)
    assert pv._kept("learner", lambda: 1 / 0) == (1.5, 2.0)  # found: not computed again
    assert [p.name for p in (tmp_path / "cache").iterdir()] == [f"{pv.code_key('learner')}.json"]
    (tmp_path / "cache" / f"{pv.code_key('learner')}.json").write_text("{not json")
    assert pv._kept("learner", lambda: [3.0]) == (3.0,)  # a broken file is computed again and replaced
    # the key follows every source file's bytes and path, and the part's name
    package = tmp_path / "pkg"
    (package / "sub").mkdir(parents=True)
    (package / "sub" / "a.py").write_text("x = 1\n")
    (package / "notes.txt").write_text("not a source")
    key = pv.code_key("learner", package)
    assert key != pv.code_key("trainer", package) and key == pv.code_key("learner", package)
    (package / "notes.txt").write_text("changed")
    assert pv.code_key("learner", package) == key
    (package / "sub" / "a.py").write_text("x = 2\n")
    edited = pv.code_key("learner", package)
    (package / "sub" / "a.py").rename(package / "a.py")
    assert len({key, edited, pv.code_key("learner", package)}) == 3
