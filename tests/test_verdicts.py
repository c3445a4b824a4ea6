"""The verdict rules (famula_lib/experiments/reading/verdicts.py): every outcome of each, on constructed data, and the
rules' text as the report prints it."""

import numpy as np
import pytest
from _fakes import NAN, C

from famula_lib.experiments.reading import claims as cl
from famula_lib.experiments.reading import verdicts as vd


# ------------------------------------------------------------------------------------------- verdict rules
def test_verdict_for_a_claimed_difference_gives_each_outcome():
    assert cl.verdict(C(18.0, 25.0), 20.0) == "reproduced"  # right side, reaches +20
    assert cl.verdict(C(-25.0, -18.0), -20.0) == "reproduced"
    assert cl.verdict(C(1.0, 6.0), 20.0) == "direction only"  # right side, wholly short of +20
    assert cl.verdict(C(-2.2, -1.3), -21.0) == "direction only"
    assert cl.verdict(C(-3.0, -1.0), 20.0) == "not reproduced"  # the other side
    assert cl.verdict(C(-2.0, 3.0), 20.0) == "not reproduced"  # holds 0, rules out +20
    assert cl.verdict(C(-2.0, 30.0), 20.0) == "inconclusive"  # holds both
    assert cl.verdict(NAN, 20.0) == "no data"
    with pytest.raises(ValueError):
        cl.verdict(C(1.0, 2.0), 0.0)


def test_equivalence_margin_scales_with_the_scores():
    assert cl.equivalence_margin(np.full(5, 2.0), np.full(5, 4.0)) == pytest.approx(0.3)  # 0.1 of the pooled 3
    assert cl.equivalence_margin(np.full(5, 50.0), np.full(5, 60.0)) == pytest.approx(5.5)
    assert cl.equivalence_margin(np.full(5, 0.2), np.full(5, 0.4)) == vd.MARGIN_FLOOR  # near 0: the floor


def test_minimally_worse_gives_each_outcome():
    m = 0.3
    assert cl.minimally_worse_verdict(C(-0.2, 0.1), m) == "reproduced"  # equal within the margin
    assert cl.minimally_worse_verdict(C(-0.25, -0.05), m) == "reproduced"  # slightly worse
    assert cl.minimally_worse_verdict(C(-0.6, -0.1), m) == "direction only"  # worse, maybe more than minimally
    assert cl.minimally_worse_verdict(C(1.2, 2.1), m) == "not reproduced"  # the committed data: L2 better
    assert cl.minimally_worse_verdict(C(0.05, 0.2), m) == "not reproduced"  # better, even within the margin
    assert cl.minimally_worse_verdict(C(-1.0, -0.5), m) == "not reproduced"  # much worse
    assert cl.minimally_worse_verdict(C(-0.5, 0.5), m) == "inconclusive"
    assert cl.minimally_worse_verdict(NAN, m) == "no data"
    # the reviewer's case: scores of ~3 %, L2 4.5 points better or worse is never "reproduced"
    margin = cl.equivalence_margin(np.full(25, 3.0), np.full(25, 3.0))
    assert cl.minimally_worse_verdict(C(4.0, 5.0), margin) == "not reproduced"
    assert cl.minimally_worse_verdict(C(-5.0, -4.0), margin) == "not reproduced"


def test_direction_verdict_gives_each_outcome():
    assert cl.direction_verdict(C(0.1, 0.5), +1) == "reproduced"
    assert cl.direction_verdict(C(-0.5, -0.1), -1) == "reproduced"
    assert cl.direction_verdict(C(-0.5, -0.1), +1) == "not reproduced"
    assert cl.direction_verdict(C(-0.1, 0.5), +1) == "inconclusive"
    assert cl.direction_verdict(NAN, -1) == "no data"


def test_dead_unit_verdict_gives_each_outcome():
    up, down, zero = C(0.05, 0.15), C(-0.1, -0.02), C(-0.02, 0.05)
    assert cl.dead_unit_verdict(up, up) == "reproduced"
    assert cl.dead_unit_verdict(down, up) == "not reproduced"  # training revives ReLU units
    assert cl.dead_unit_verdict(up, down) == "not reproduced"  # ELU loses more
    assert cl.dead_unit_verdict(up, zero) == "inconclusive"
    assert cl.dead_unit_verdict(zero, up) == "inconclusive"
    assert cl.dead_unit_verdict(NAN, up) == "no data"


def test_the_rules_text_is_the_rule_functions_docstrings():
    for f in (cl.verdict, cl.minimally_worse_verdict, cl.direction_verdict, cl.dead_unit_verdict):
        assert " ".join(f.__doc__.split()) in vd.VERDICT_RULES_TEXT
    for claim_id in ("C2", "C3", "C4", "C8", "C9", "C10a", "C10b", "C11"):
        assert claim_id in vd.VERDICT_RULES_TEXT
