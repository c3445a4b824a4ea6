# ---
# jupyter:
#   jupytext:
#     text_representation:
#       extension: .py
#       format_name: percent
#   kernelspec:
#     display_name: Python 3 (ipykernel)
#     language: python
#     name: python3
# ---

# %% [markdown]
# # 05 · Reward structure (Section V-A)
#
# > *"Tutoring reward (r = 0.15) is given with 10% chance when the robot moves towards one of the clock hands. Goal
# > derived reward with magnitude r = 1 is given every time-step the robot achieves to move a clock hand. [...]
# > Penalty rewards are given when the robot tries to leave its operating area on the table (r = -1) or when the
# > robot stalls for more than 10 time-steps (r = -0.15)."*
#
# > *"Goal derived reward alone seems to be insufficient to learn a good policy. Goal derived reward in combination
# > with small tutoring rewards improves the performance of the learned models significantly and achieves the highest
# > maximum score of all models. [...] the average score [...] is best when all three reward signals are combined."*
#
# The three settings differ only in their reward signals (`famula_lib/world/rewards.py`; "towards" and "stalled" are
# defined there); all use Boltzmann exploration and L1 regularisation, the paper's best configuration.
#
# The comparison is taught where the learner learns: first in the **chosen world** (`drive_50mN`, the world the
# learnability rule chose in notebook 04) with the paper's literal learner, then there with a **long memory** (a replay
# of 100,000 instead of 1500 (a deviation): Table I at 25 runs where it is complete, else the sensitivity study's runs of
# the same learner). Both are committed records, read in seconds at every profile
# (`famula_lib/experiments/paper/sections.py`). The last part, **train it yourself**, depends on the profile: at `teach`
# it trains every setting small (2 runs x 12 episodes) with the long memory in `drive_100mN`, the map's fastest
# learner, where the curves leave the random band within minutes; at `full` it reads the **first world**
# (`plausible`, where no setting rises above the random policy's level) as a short aside, and trains it small at
# `smoke` and `quick`.

# %% tags=["parameters"]
profile = "quick"  # smoke | quick | teach | full: what "train it yourself" shows (see below)
seed = 0  # the seed of what this notebook trains; every run's streams derive from (seed, run)

# %%
from famula_lib.artifact.notebook import check_parameters

params = check_parameters(globals(), profile=str, seed=int)

# %%
import matplotlib.pyplot as plt
from IPython.display import Markdown, display

from famula_lib.artifact.notebook import folded
from famula_lib.experiments.paper.sections import (
    claims_markdown,
    profile_group,
    section_answer_table,
    section_bullets,
    section_groups,
)
from famula_lib.experiments.reading.plots import figure_path, occupancy_figure, section_curves
from famula_lib.experiments.reading.relative import PRIMARY_READING
from famula_lib.experiments.reading.tables import section_tables

chosen, long_memory = section_groups("V-A")
groups = (chosen, long_memory)
for g in groups:
    print(f"{g.title}: {g.description}")

# %% [markdown]
# ## What we find
#
# Three bullets computed from the records (`section_bullets`, `famula_lib/experiments/paper/sections.py`), from the
# same cells as the README's answer table: the paper's best configuration against the random policy, how many of C4-C6 hold, and
# what is left of the best with learning off. Read the paper's memory first, then what a long memory changes.

# %%
display(Markdown(section_bullets(groups, "V-A")))

# %% [markdown]
# ## Learning curves
#
# The score after every training episode (the percentage of its steps in which a hand moved), mean +- one standard
# deviation over runs. The grey band is the random policy (mean +- one standard deviation of its episodes), the dashed
# lines the paper's score_avg (named at the top edge when they lie above our range); the y axis fits our curves, and
# the narrow right-hand panel shows the same on the paper's 0-100 scale. Look at where the curves part from the grey
# band, and whether they part from each other.

# %%
for g in groups:
    fig = section_curves(g.records, f"reward structure, {g.title}: training score per episode")
    fig.savefig(figure_path(f"reward_structure_curves{g.figure_suffix}.png", profile), dpi=120)
    plt.show()

# %% [markdown]
# ## Table I rows of this section
#
# A run's score is the mean over its last 10 episodes (the paper does not say which episodes; see notebook 08), read
# on the training episodes (*train*, the paper's reading) and on the greedy evaluation episode played after each one
# (*greedy*: no exploration, no learning). Folded: open the rows of the setup you want.

# %%
for g in groups:
    display(Markdown(folded(f"Table I rows: {g.title}", section_tables(g.records, "V-A")["table"])))

# %% [markdown]
# ## The paper's claims, relative and absolute
#
# Each claim compares two settings. The *relative* reading divides the difference by the baseline's level (ours
# A / B - 1 against the paper's own ratio), the *absolute* one keeps it in points against the paper's points. The
# verdict rules are the same (`famula_lib/experiments/reading/verdicts.py`): *reproduced* when the 95 % bootstrap interval
# excludes 0 on the paper's side and reaches the paper's effect; *direction only* when it excludes 0 on the paper's
# side but falls short; *not reproduced* when it excludes 0 on the other side or excludes the paper's effect;
# *inconclusive* otherwise. The table is the primary reading (relative, train), the README's own cells; the others
# (absolute, greedy) are folded below it.

# %%
display(Markdown(section_answer_table(groups, "V-A")))
display(Markdown(folded("Every reading: relative and absolute, train and greedy, with the rule of which decides",
                        PRIMARY_READING + "\n\n" + "\n\n".join(
                            f"**{g.title}, {m} reading**\n\n" + claims_markdown(g.records, "V-A", m)
                            for g in groups for m in ("train", "greedy")))))

# %% [markdown]
# ## Where the fingertip went
#
# The fingertip's position in every step of each setting's last 10 episodes, over all runs, on an 8 x 8 grid over the
# operating area (the records' histograms), one colour scale per figure. The fraction of steps in the outer ring of
# cells says how much of its time a policy spends against the boundary, where no hand can be reached; the penalty
# reward is the one that punishes trying to leave the area.

# %%
for g in groups:
    last_occupancy = {r.setting.label: r.positions[:, -10:].sum(axis=(0, 1)) for r in g.records.values()}
    fig = occupancy_figure(last_occupancy, f"fingertip occupancy, last 10 episodes, all runs ({g.title})")
    fig.savefig(figure_path(f"reward_occupancy{g.figure_suffix}.png", profile), dpi=120)
    plt.show()

# %% [markdown]
# ## Train it yourself, or the first world
#
# At profile `teach` this trains the three reward settings and the random policy here, 2 runs x 12 episodes each, in `drive_100mN`
# (the learnability map's fastest learner, the world of notebook 03's reference run) with a replay of 100,000 and
# the temperature annealed over 5 episodes (`famula_lib.experiments.registry.settings.TEACH`): minutes, and the curves leave
# the random band for good from episode 7-10 (measured with `reading.plots.leaves_band` on the teach records trained at b4a1517). At every other profile it shows the world we built first (notebook 01,
# `plausible`, one update every 4 steps), where at the full protocol every setting scores at the floor, at or below
# the random policy's level; notebook 04 tells how the chosen world replaced it. At `full` it reads the committed
# records, at `smoke` and `quick` it trains them small.

# %%
own = profile_group("V-A", profile, seed)
print(own.description)
fig = section_curves(own.records, f"reward structure, {own.title}: training score per episode")
fig.savefig(figure_path(f"reward_structure_curves{own.figure_suffix}.png", profile), dpi=120)
plt.show()
display(Markdown(section_tables(own.records, "V-A")["table"]))
display(Markdown(section_bullets([own], "V-A")))

# %% [markdown]
# ## Exercises: predict, then run
#
# Write your prediction down first, then add a cell and check. Exercises 1 and 2 read the records already loaded
# (seconds); 3 trains. The readings are `famula_lib/experiments/reading/tables.py`'s, the rules
# [famula_lib/experiments/reading/verdicts.py](../famula_lib/experiments/reading/verdicts.py)'s.
#
# 1. **Which episodes count.** A run's score is the mean of its last 10 episodes. Predict how C4-C6 move in the
#    chosen world if it is the mean of *all* its episodes, in points and as a ratio, and whether any verdict
#    changes: run `display(Markdown(claims_markdown(chosen.records, "V-A", last=100)))` and compare with the
#    chosen world's train table (folded above, under "Every reading").
# 2. **What more runs would do.** C4 reads *direction only* in points in the chosen world. Predict its verdict if we
#    had four times as many runs with the same mean, so that the interval is about half as wide. Check by the rule:
#
#    ```python
#    from famula_lib.experiments.reading.claims import judge_claims, verdict
#    from famula_lib.experiments.reading.tables import Comparison, measure_scores
#    scores = {n: measure_scores(r, "train") for n, r in chosen.records.items()}
#    c4 = next(j for j in judge_claims(scores) if j.claim.id == "C4")
#    d, low, high = c4.comparison.difference, c4.comparison.ci_low, c4.comparison.ci_high
#    verdict(Comparison(d, d - (d - low) / 2, d + (high - d) / 2, c4.comparison.p_improvement), c4.claim.paper_difference)
#    ```
# 3. **Two runs against twenty-five.** Run this notebook with `profile="teach"` (it trains its own settings, one
#    after the other, minutes; or `make reproduce PROFILE=teach` for every notebook, on both cores; the outputs go to
#    `build/executed/teach/`, the committed copy stays). Before you look, predict whether its 2 runs per setting put
#    the three reward settings in the order the 25 runs above put them, and how far you would trust a verdict drawn
#    from 2 runs.
#
# <details><summary>Worked answers (open after predicting)</summary>
#
# 1. **Smaller in points, and the verdicts of C4 and C6 stay.** The first 10 episodes, while the temperature anneals
#    from 1 to 0.01, score near the random policy's level for every setting; the settings part only as their
#    policies settle, so averaging in the early episodes pulls every setting towards the random level and the
#    differences towards 0. Look at C5 too: with 100 episodes in each run's mean its relative interval is narrower,
#    and whether it still reaches the paper's +39 % decides between *inconclusive* and *not reproduced*.
# 2. **Still direction only.** The rule asks for an interval that excludes 0 on the paper's side *and* reaches the
#    paper's difference; more runs narrow the interval around our difference and take its far end further from the
#    paper's -21 points. More runs cannot turn a small effect into the paper's large one. The relative reading of
#    the same records (the table above) is the other way to ask: it compares C4's ratio with the paper's ratio, which
#    does not depend on the world's level.
# 3. **Any order, and not at all.** Two runs per setting can put the settings in any order: the settings' levels
#    differ by less than two runs of one setting differ from each other. A bootstrap interval over 2 runs only spans
#    the two values, so it looks narrow and means little, and a verdict drawn from it is not evidence; that is why
#    the section's verdicts are read on the 25 runs. Compare the order you see with the chosen world's above.
#
# </details>

# %%
from famula_lib.artifact.notebook import provenance

provenance(profile)
