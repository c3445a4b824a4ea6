"""``paper_results.md``, composed section by section in reading order (notebook 08 writes it; ``tests/
test_committed_results.py`` rebuilds it from the committed records and finds every section in the committed file).

:func:`paper_results_sections` is the document as a list of sections, each the markdown of one function;
the file is the list joined by newlines (one blank line between sections). In reading order:

1. the title and the provenance stamp (:func:`title_markdown`);
2. the answer: one screen (:func:`famula_lib.experiments.paper.answer.answer_screen`);
3. the reproducibility summary (:func:`famula_lib.experiments.paper.summary.reproducibility_summary`), the
   learnability map (:func:`famula_lib.experiments.paper.learnability_map.learnability_markdown`), and
   the choice told with how sure the records make it (:mod:`famula_lib.experiments.paper.paper_scale_report`);
4. the reference policies (:func:`reference_policies_markdown`);
5. Table I at the paper's scale, its peer and the memory axis (:mod:`famula_lib.experiments.paper.paper_scale_report`);
6. Table I in the chosen world (:func:`famula_lib.experiments.paper.chosen_world_report.chosen_world_markdown`);
7. the first world's Table I, the verdict rules, the claims of Section V in both readings, the claims outside Table
   I, the sensitivity study and the hyperparameter search (the functions below);
8. the records' provenance (:func:`records_provenance`).

Every section ends with a newline; no section looks into another's text.
"""

from __future__ import annotations

import json
from collections import defaultdict
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from famula_lib.experiments.paper.answer import answer_screen
from famula_lib.experiments.paper.chosen_world_report import chosen_world_markdown
from famula_lib.experiments.paper.learnability_map import learnability_markdown
from famula_lib.experiments.paper.multiverse_report import (
    MULTIVERSE_FIGURE,
    multiverse_figure,
    multiverse_markdown,
    points_with_records,
)
from famula_lib.experiments.paper.paper_scale_report import (
    choice_markdown,
    memory_markdown,
    paper_scale_markdown,
    peer_markdown,
)
from famula_lib.experiments.paper.summary import reproducibility_summary
from famula_lib.experiments.paper.transfer_report import TRANSFER_FIGURE, arms_figure, transfer_markdown
from famula_lib.experiments.paper.trust_report import TRUST_FIGURE, ladder_figure, trust_markdown, trust_records
from famula_lib.experiments.reading.claims import (
    CLAIMS_HEADER,
    EXTRA_CLAIMS_HEADER,
    TABLE_CLAIMS,
    claims_rows,
    judge_claims,
)
from famula_lib.experiments.reading.statistics import MEASURES, measure_scores, records_world, run_scores
from famula_lib.experiments.reading.tables import (
    TABLE_I_HEADER,
    markdown_table,
    search_table_rows,
    table_i_rows,
    table_row,
)
from famula_lib.experiments.reading.verdicts import VERDICT_RULES_TEXT
from famula_lib.experiments.registry.settings import SCRATCH_PROFILES
from famula_lib.experiments.runs.provenance import record_folders
from famula_lib.experiments.runs.records import RESULTS_DIR
from famula_lib.paths import REPO_ROOT

__all__ = [
    "claims_markdown",
    "extra_claims_markdown",
    "first_world_markdown",
    "paper_results_path",
    "paper_results_sections",
    "records_provenance",
    "reference_policies_markdown",
    "robustness_figures",
    "search_rows_markdown",
    "sensitivity_markdown",
    "title_markdown",
    "verdict_rules_markdown",
]


def _text(lines: Sequence[str]) -> str:
    """A section's lines as its markdown: each line ends with a newline (``lines`` ends with ``""``)."""
    return "\n".join(lines)


def paper_results_path(profile: str, root: Path | None = None) -> Path:
    """Where notebook 08 writes the report of a profile: ``paper_results.md`` (the committed one) only for the paper's
    ``full`` profile, ``build/paper_results_<profile>.md`` for any other, so a smaller run never overwrites it."""
    base = root if root is not None else REPO_ROOT
    return base / "paper_results.md" if profile == "full" else base / "build" / f"paper_results_{profile}.md"


def paper_results_sections(
    records_by_setting: Mapping[str, object],
    profile: str,
    provenance_line: str,
    calibration: Mapping[str, np.ndarray],
    extra_claims: Sequence[object] = (),
    sensitivity: Mapping[str, Mapping[str, object]] | None = None,
    search_rows: Sequence[Mapping[str, object]] = (),
    wall_seconds: Mapping[str, float] | None = None,
    last: int = 10,
    *,
    seed: int = 0,
    screen: str | None = None,
    out: Path | None = None,
) -> list[str]:
    """``paper_results.md`` as its sections in reading order (each a markdown block ending with a newline).

    ``records_by_setting``: the first world's Table I (setting name -> records, profile ``profile``, seed ``seed``);
    ``extra_claims``: :class:`~famula_lib.experiments.reading.claims.ClaimResult` (or rows); ``sensitivity``: variant
    -> setting name -> records; ``search_rows``: the hyperparameter search's summary rows; ``screen``: the answer (by
    default :func:`~famula_lib.experiments.paper.answer.answer_screen` of ``out``); ``out``: the results folder that
    the sections read their other records from (default ``results/``)."""
    if screen is None:
        screen = answer_screen(out, last)
    sections = [
        title_markdown(provenance_line),
        screen + "\n",
        reproducibility_summary(out),
        learnability_markdown(out),
        _text(choice_markdown(out)),
        reference_policies_markdown(calibration),
        _text(paper_scale_markdown(out, last)),
        _text(peer_markdown(out, last)),
        _text(trust_markdown(out, last)),
        _text(multiverse_markdown(out)),
        _text(transfer_markdown(out)),
        _text(memory_markdown(out, last)),
        _text(chosen_world_markdown(records_by_setting, profile, seed, last, out)),
        first_world_markdown(records_by_setting, profile, last, wall_seconds),
        verdict_rules_markdown(),
        *(claims_markdown(records_by_setting, measure, last) for measure in MEASURES),
    ]
    if extra_claims:
        sections.append(extra_claims_markdown(extra_claims))
    if sensitivity:
        sections.append(sensitivity_markdown(sensitivity, last))
    if search_rows:
        sections.append(search_rows_markdown(search_rows))
    return [*sections, records_provenance(out)]


def robustness_figures(out: Path | None = None, last: int = 10) -> dict:
    """The figures of the sections "Is it our code?", "Is it our world?" and "Beyond the paper" (file name ->
    Figure), for notebook 08 to save beside paper_results.md."""
    return {TRUST_FIGURE: ladder_figure(trust_records(out, last)),
            MULTIVERSE_FIGURE: multiverse_figure(points_with_records(out)),
            TRANSFER_FIGURE: arms_figure("minute", out)}


# ------------------------------------------------------------------------------------------------------- sections
def title_markdown(provenance_line: str) -> str:
    """The title and the stamp: which notebook wrote the file, at which commit and when."""
    return _text([
        "# paper_results: the paper's numbers beside ours",
        "",
        (f"Generated by `notebooks/08_table_i_figure_4.py` ({provenance_line}). Do not edit by hand: "
         "`make reproduce` rewrites it from the records in `results/`."),
        "",
    ])


def reference_policies_markdown(calibration: Mapping[str, np.ndarray]) -> str:
    """The reference policies' scores (not learned), from the calibration's episodes (policy -> scores)."""
    return _text([
        "## Scale: reference policies (not learned)",
        "",
        markdown_table(("policy", "episodes", "score mean", "score std"),
                       [[k, len(v), float(np.mean(v)), float(np.std(v))] for k, v in calibration.items()]),
        "",
        ("These are whole episodes from the calibration's own seeds (one per episode). Table I's *random* row is the "
         "same policy on other episodes and random streams (each run's last episodes, averaged), so the two means "
         "differ by sampling: compare each with its own interval, not with each other's digits."),
        "",
    ])


def _train_frequency(records_by_setting: Mapping[str, object]) -> str:
    found = sorted({r.spec.dqn.train_frequency for r in records_by_setting.values() if r.spec.learns})
    return "/".join(str(f) for f in found) or "-"


def first_world_markdown(records_by_setting: Mapping[str, object], profile: str, last: int = 10,
                         wall_seconds: Mapping[str, float] | None = None) -> str:
    """Table I in the first world, both readings, beside the paper's; with each setting's training wall time."""
    world = records_world(list(records_by_setting.values()))
    lines = [
        (f"## Table I in the first world (`{world}`, profile `{profile}`, its learner: one update every "
         f"{_train_frequency(records_by_setting)} steps)"),
        "",
        (f"A run's score is the mean of its last {last} episodes. *train*: the training episodes themselves (with "
         "exploration, learning on); *greedy*: the greedy evaluation episode (no exploration, no learning) played after "
         "each training episode. Figure 4's caption (\"evaluation of the system's score after every training episode\", "
         "\"25 evaluation runs\") reads most naturally as the training score logged after each episode; the paper never "
         "describes a separate evaluation policy, so we take the *train* reading as the paper's and show both. "
         "sigma is the population standard deviation over runs; the CI is a 95 % bootstrap interval of the average."),
        "",
        markdown_table(TABLE_I_HEADER, table_i_rows(records_by_setting, last)),
        "",
    ]
    if wall_seconds:
        lines += ["Training wall time per setting (seconds, one process each, two at a time on 2 cores): "
                  + ", ".join(f"{k} {v:.0f}" for k, v in wall_seconds.items()) + ".", ""]
    return _text(lines)


def verdict_rules_markdown() -> str:
    """How each claim is judged (:data:`~famula_lib.experiments.reading.verdicts.VERDICT_RULES_TEXT`)."""
    return _text(["## Verdict rules", "",
                  ("Each claim compares one number per run of two settings (or agents): the difference of the means "
                   "with a 95 % bootstrap interval (runs resampled within each side) and P(A > B), the chance that a "
                   "random run of A beats one of B. Each row names the world of its records and its reading (*train* "
                   "or *greedy*). The rules:"), "", VERDICT_RULES_TEXT, ""])


def claims_markdown(records_by_setting: Mapping[str, object], measure: str, last: int = 10) -> str:
    """The claims of Section V judged on the first world's records in one reading (``train`` or ``greedy``)."""
    return _text([f"## Claims of Section V, *{measure}* reading", "",
                  markdown_table(CLAIMS_HEADER, claims_rows(records_by_setting, last, measure)), ""])


def extra_claims_markdown(extra_claims: Sequence[object]) -> str:
    """The claims measured outside Table I (ClaimResults or rows)."""
    rows = [r.row() if hasattr(r, "row") else list(r) for r in extra_claims]
    return _text(["## Claims measured outside Table I", "", markdown_table(EXTRA_CLAIMS_HEADER, rows), ""])


def sensitivity_markdown(sensitivity: Mapping[str, Mapping[str, object]], last: int = 10) -> str:
    """The first world's verdicts under each reading of an open choice (variant -> setting name -> records)."""
    world = records_world([r for recs in sensitivity.values() for r in recs.values()])
    lines = ["## Sensitivity: the verdicts under the paper's open choices", "",
             (f"Profile `sensitivity` (fewer runs and episodes than the paper's), world `{world}`, *train* reading. "
              "Each column is one reading of an open choice; each cell is our difference [95 % CI] and the verdict."),
             ""]
    cells: dict[str, list[str]] = {c.id: [] for c in TABLE_CLAIMS}
    for variant_records in sensitivity.values():
        scores = {n: measure_scores(r, "train") for n, r in variant_records.items()}
        for j in judge_claims(scores, last):
            cells[j.claim.id].append("-" if j.comparison is None else f"{j.comparison.text(1)}: **{j.verdict}**")
    lines += [markdown_table(("id", "claim", *sensitivity.keys()),
                             [[c.id, c.text, *cells[c.id]] for c in TABLE_CLAIMS]), ""]
    avg_rows = []
    for variant, variant_records in sensitivity.items():
        for rec in variant_records.values():
            r = table_row(run_scores(rec.scores, last))
            avg_rows.append([variant, rec.setting.label, r.score_avg, r.sigma_avg, r.runs])
    return _text([*lines, markdown_table(("variant", "setting", "train avg", "sigma", "runs"), avg_rows), ""])


def search_rows_markdown(search_rows: Sequence[Mapping[str, object]]) -> str:
    """The first world's randomized grid search (``results/search/summary.json``'s rows)."""
    keys, rows = search_table_rows(search_rows)
    return _text(["## Hyperparameter search", "",
                  ("Randomized grid search (`python -m famula_lib.experiments.studies.search`) on the paper's best configuration, "
                   "profile `search`, seeds disjoint from the evaluation runs; ranked by the training score of the "
                   "last 5 episodes."), "",
                  markdown_table(keys, rows), ""])


def records_provenance(out: Path | None = None) -> str:
    """Which code made each block of records: per results folder group, the git commits, the update path and the
    behaviour-fingerprint digests stored with its records (all of them current: ``provenance --check``)."""
    root = out if out is not None else RESULTS_DIR
    groups: dict[tuple, list] = defaultdict(list)
    for folder in record_folders(root):
        if SCRATCH_PROFILES & set(folder.relative_to(root).parts[:2]):
            continue  # a reader's or the tests' smaller runs (git-ignored): not part of the committed reproduction
        rel = folder.relative_to(root)
        if "chunks" in rel.parts:
            continue  # a setting's finished chunks, committed before the rest of it has run: listed once merged
        meta = json.loads((folder / "meta.json").read_text())
        block = str(rel.parent)
        fp = meta.get("behaviour", {})
        world = meta.get("world", "plausible")
        digests = " ".join(f"{k.split(':')[0]} {fp[k]['digest']}" for k in (f"world:{world}", "learner", "trainer")
                           if k in fp)
        commit = meta.get("git_commit") or (f"source hash {meta['code_version']} (results/behaviour_migration.json)"
                                            if "code_version" in meta else "?")
        update = meta.get("update") or ("- (random policy)" if "random" in rel.name else "-")
        groups[(block, world, commit, update, digests)].append(rel.name)
    rows = [[f"`results/{b}/`", w, c, u, d, len(v)] for (b, w, c, u, d), v in sorted(groups.items())]
    return "\n".join(["## Provenance of the records", "",
                      ("Every block of records, the commit that made it, its update path and the behaviour "
                       "fingerprint stored with it (`python -m famula_lib.experiments.runs.provenance --check` checks them "
                       "all against the code; `tests/test_provenance.py` runs it)."), "",
                      markdown_table(["records", "world", "git commit", "update", "behaviour fingerprint",
                                      "settings"], rows), ""])
