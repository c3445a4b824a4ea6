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
# # 07 · Regularisation (Section V-C)
#
# > *"We found that applying L1 regularization improved differentiation of Q values in opportunistic states [...]
# > The regularization strength (lambda = 0.1) was optimized by grid search. L2 regularization was also applied but
# > performed minimally worse than L1. [...] applying dropout with rho = 0.5 in this setting lowered the performance of
# > the robot drastically."*
#
# L1 here is lambda = 0.1 times the *mean* |theta| over all weights and biases (0.1 times their sum, tens of thousands
# of terms, crushes the network within one episode; see `famula_lib/learner/agent.py`). L2 is 0.1 times the mean
# theta^2. Dropout drops hidden units with probability 0.5 during training updates.
#
# The paper measures the "differentiation" of Q-values by the entropy of softmax(Q) (eq. 11): low entropy, clear
# peaks. Every training step records that entropy, split by whether the fingertip is within 3 cm of a hand
# (*opportunistic* states, where pushing pays) or not.
#
# As in notebooks 05 and 06, the comparison is taught where the learner learns: the **chosen world** (`drive_50mN`)
# with the paper's literal learner, then with a **long memory** (a replay of 100,000), both committed records read in
# seconds at every profile (`famula_lib/experiments/paper/sections.py`); the **first world** (`plausible`) is a short aside
# at the end, the part you can train yourself.

# %% tags=["parameters"]
profile = "quick"  # smoke | quick | teach | full: what "train it yourself" shows (see the end)
seed = 0  # the seed of what this notebook trains

# %%
from famula_lib.artifact.notebook import check_parameters

params = check_parameters(globals(), profile=str, seed=int)

# %%
import matplotlib.pyplot as plt
from IPython.display import Markdown, display

from famula_lib.artifact.notebook import folded
from famula_lib.experiments.paper.sections import (
    claims_markdown,
    extra_claims_markdown,
    profile_group,
    section_answer_table,
    section_bullets,
    section_groups,
)
from famula_lib.experiments.reading.plots import entropy_figure, figure_path, section_curves
from famula_lib.experiments.reading.relative import PRIMARY_READING
from famula_lib.experiments.reading.tables import run_means, section_tables

last = 10  # C9's window and a run's Table I score: its last 10 episodes
chosen, long_memory = section_groups("V-C")
groups = (chosen, long_memory)
for g in groups:
    print(f"{g.title}: {g.description}")

# %% [markdown]
# ## What we find
#
# Three bullets computed from the records (`section_bullets`, `famula_lib/experiments/paper/sections.py`), from the
# same cells as the README's answer table: the paper's best configuration against the random policy, how many of C9-C11 hold, and
# what is left with learning off. Read which regulariser hurts, and whether "minimally worse" and "drastically"
# describe what the records show.

# %%
display(Markdown(section_bullets(groups, "V-C", last=last)))

# %% [markdown]
# ## Learning curves and Table I rows
#
# Mean +- one standard deviation over runs; the grey band is the random policy, the dashed lines the paper's
# score_avg (named at the top edge when they lie above our range; the right-hand panel is the paper's 0-100 scale).
# Look at when dropout's curve parts from the others, and whether L1, L2 and no regularisation part at all.

# %%
for g in groups:
    fig = section_curves(g.records, f"regularisation, {g.title}: training score per episode")
    fig.savefig(figure_path(f"regularization_curves{g.figure_suffix}.png", profile), dpi=120)
    plt.show()
    display(Markdown(folded(f"Table I rows: {g.title}", section_tables(g.records, "V-C")["table"])))

# %% [markdown]
# ## The paper's claims, relative and absolute
#
# C10a (L1 beats none), C10b (L2 "minimally worse" than L1) and C11 (dropout lowers performance drastically) in the
# relative reading (ours A / B - 1 against the paper's ratio) beside the absolute one (points), on both readings of
# the score; the rules are `famula_lib/experiments/reading/verdicts.py`'s (notebook 05 states them). C10b has no number in the
# paper: in points it is judged against a margin of a tenth of the two settings' pooled score_avg, as a ratio
# against a tenth of L1's level with a 90 % interval (two one-sided tests; `famula_lib/experiments/reading/relative.py`).
# The table is the primary reading (relative, train), the README's own cells, with C9 from the next part; the others
# (absolute, greedy) are folded below it.

# %%
display(Markdown(section_answer_table(groups, "V-C", last=last)))
display(Markdown(folded("Every reading: relative and absolute, train and greedy, with the rule of which decides",
                        PRIMARY_READING + "\n\n" + "\n\n".join(
                            f"**{g.title}, {m} reading**\n\n" + claims_markdown(g.records, "V-C", m)
                            for g in groups for m in ("train", "greedy")))))

# %% [markdown]
# ## Q-value entropy (eq. 11) in opportunistic states and elsewhere: C9 and C9b
#
# Per run: the mean entropy over its last 10 episodes. The maximum, uniform Q-values, is log 6. C9 is the paper's
# claim as it states it (L1's entropy near a hand below no regularisation's); C9b is our own question, not the
# paper's, whether the sharpening is larger near the hands than away from them.

# %%
for g in groups:
    learners = {n: r for n, r in g.records.items() if n != "random"}
    near = {r.setting.label: run_means(r.entropy_near, last) for r in learners.values()}
    far = {r.setting.label: run_means(r.entropy_far, last) for r in learners.values()}
    fig = entropy_figure(near, far, f"Q-value differentiation ({g.title})")
    fig.savefig(figure_path(f"q_entropy{g.figure_suffix}.png", profile), dpi=120)
    plt.show()
display(Markdown(folded("C9 and C9b as the paper states them, with their numbers",
                        extra_claims_markdown(groups, "V-C", last=last))))

# %% [markdown]
# ## Train it yourself, or the first world
#
# At profile `teach` this trains the four regularisation settings and the random policy here, 2 runs x 12 episodes each, in `drive_100mN`
# (the learnability map's fastest learner, the world of notebook 03's reference run) with a replay of 100,000 and
# the temperature annealed over 5 episodes (`famula_lib.experiments.registry.settings.TEACH`): minutes, and the curves leave the
# random band within the 12 episodes. At every other profile it shows the world we built first (notebook 01,
# `plausible`, one update every 4 steps), where at the full protocol every setting scores at the floor, at or below
# the random policy's level; notebook 04 tells how the chosen world replaced it. At `full` it reads the committed
# records, at `smoke` and `quick` it trains them small.

# %%
own = profile_group("V-C", profile, seed)
print(own.description)
fig = section_curves(own.records, f"regularisation, {own.title}: training score per episode")
fig.savefig(figure_path(f"regularization_curves{own.figure_suffix}.png", profile), dpi=120)
plt.show()
display(Markdown(section_tables(own.records, "V-C")["table"]))
display(Markdown(section_bullets([own], "V-C", last=last)))

# %% [markdown]
# ## Exercises: predict, then run
#
# Write your prediction down first, then add a cell and check; 1 and 2 take seconds on the records loaded above, 3
# trains. The rules are in [famula_lib/experiments/reading/verdicts.py](../famula_lib/experiments/reading/verdicts.py).
#
# 1. **How much worse is "minimally worse"?** In points, C10b (L2 against L1) is judged against an equivalence
#    margin of a tenth of the two settings' pooled score_avg, at least 0.1 points. Predict the chosen world's margin
#    and the verdict from its Table I rows above, then check:
#    `from famula_lib.experiments.reading.claims import equivalence_margin`,
#    `from famula_lib.experiments.reading.tables import run_scores` (a run's mean over its last 10 episodes) and
#    `equivalence_margin(run_scores(chosen.records["l2"].scores), run_scores(chosen.records["goal_tutoring_penalty"].scores))`.
# 2. **A longer window for C9.** Predict C9's verdict in the chosen world over the last 50 episodes instead of 10,
#    then check: `from famula_lib.experiments.paper.sections import extra_claims`, then
#    `extra_claims(chosen.records, "V-C", last=50)[0].verdict`.
# 3. **Dropout at 2 runs.** Run this notebook with `profile="teach"` (minutes; or `make reproduce PROFILE=teach`
#    for every notebook, outputs in `build/executed/teach/`). Before you look, predict whether C11's direction
#    (dropout minus L1; the paper: -54 points) shows even there, and whether the order of the other three does.
#
# <details><summary>Worked answers (open after predicting)</summary>
#
# 1. **A tenth of the mean of the two train avg values, and inconclusive.** The margin is 0.1 x (L2's score_avg +
#    L1's score_avg) / 2: read both off the chosen world's Table I rows. L2 minus L1's interval reaches past the
#    margin, so the records show neither "within the margin" nor "worse by more than the margin"; compare the C10b
#    row of each group, and the long memory's relative reading, whose 90 % interval is judged against a tenth of
#    L1's level.
# 2. **The same verdict.** Over 50 episodes the near-a-hand difference keeps its sign and its interval stays below 0
#    (check the evidence too: `extra_claims(chosen.records, "V-C", last=50)[0].evidence`). What the window changes is
#    the size of the effect and the width of its interval; C9b, our own contrast, is a second row and decides nothing
#    about C9.
# 3. **Dropout's yes, the others' no.** Dropout's network, which drops half of its units in every update, does not
#    learn in 12 episodes and its policy ends below the random one, so C11's direction shows even at this size. The
#    differences among the other three are for 2 runs to hide: a bootstrap interval over 2 runs only spans the two
#    values.
#
# </details>

# %%
from famula_lib.artifact.notebook import provenance

provenance(profile)
