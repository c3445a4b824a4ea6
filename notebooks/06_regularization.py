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
# # 06 · Regularisation (Section V-C)
#
# > *"We found that applying L1 regularization improved differentiation of Q values in opportunistic states [...]
# > The regularization strength (lambda = 0.1) was optimized by grid search. L2 regularization was also applied but
# > performed minimally worse than L1. [...] applying dropout with rho = 0.5 in this setting lowered the performance of
# > the robot drastically."*
#
# L1 here is lambda = 0.1 times the *mean* |theta| over all weights and biases (0.1 times their sum, ~38,900 terms,
# crushes the network within one episode; see `famula_lib/learner/agent.py`). L2 is 0.1 times the mean theta^2. Dropout
# drops hidden units with probability 0.5 during training updates.
#
# The paper measures the "differentiation" of Q-values by the entropy of softmax(Q) (eq. 11): low entropy, clear
# peaks. Every training step records that entropy, split by whether the fingertip is within 3 cm of a hand
# (*opportunistic* states, where pushing pays) or not.

# %% tags=["parameters"]
profile = "quick"  # smoke | quick | full
seed = 0

# %%
from famula_lib.artifact.notebook import check_parameters

params = check_parameters(globals(), profile=str, seed=int)

# %%
import matplotlib.pyplot as plt
from IPython.display import Markdown, display

from famula_lib.experiments.records import run_setting
from famula_lib.experiments.settings import get_protocol
from famula_lib.experiments.findings import regularization_findings
from famula_lib.experiments.plots import entropy_figure, figure_path, section_curves
from famula_lib.experiments.claims import c9_as_stated
from famula_lib.experiments.report import run_means, section_tables

protocol = get_protocol(profile)
names = ["goal_tutoring_penalty", "no_regularization", "l2", "dropout"]
records = {n: run_setting(n, profile, seed=seed) for n in names}
print(protocol)

# %% [markdown]
# ## Learning curves, Table I rows, claims
#
# Mean +- one standard deviation over runs; the dashed lines are the paper's score_avg (named at the top edge when
# they lie above our range; the right-hand panel is the paper's 0-100 scale). This section trains no random policy:
# notebooks 04 and 05 show its band.

# %%
fig = section_curves(records, f"regularisation: training score per episode ({profile})")
fig.savefig(figure_path("regularization_curves.png", profile), dpi=120)
plt.show()
tables = section_tables(records, "V-C")
display(Markdown(tables["table"]))
for measure in ("train", "greedy"):
    print(f"reading: {measure} episodes")
    display(Markdown(tables[measure]))

# %% [markdown]
# ## Q-value entropy (eq. 11) in opportunistic states and elsewhere
#
# Per run: the mean entropy over its last 10 episodes. The maximum, uniform Q-values, is log 6 = 1.79.

# %%
last = min(10, protocol.episodes)
near = {records[n].setting.label: run_means(records[n].entropy_near, last) for n in names}
far = {records[n].setting.label: run_means(records[n].entropy_far, last) for n in names}
fig = entropy_figure(near, far, f"Q-value differentiation ({profile})")
fig.savefig(figure_path("q_entropy.png", profile), dpi=120)
plt.show()
for row in c9_as_stated(records["goal_tutoring_penalty"], records["no_regularization"], last):
    print(f"{row.id}: {row.evidence} -> {row.verdict} ({row.text})")

# %% [markdown]
# ## Exercises: predict, then run
#
# Write your prediction down first, then check; 1 and 2 take seconds on the records loaded above, 3 trains. The
# rules are in [famula_lib/experiments/claims.py](../famula_lib/experiments/claims.py).
#
# 1. **How much worse is "minimally worse"?** C10b (L2 against L1) has no number in the paper; our rule gives it an
#    equivalence margin of a tenth of the two settings' pooled score_avg, at least 0.1 points. Predict the margin and
#    the verdict from the Table I rows above, then check:
#    `from famula_lib.experiments.claims import equivalence_margin`,
#    `from famula_lib.experiments.report import run_scores` (a run's mean over its last 10 episodes) and
#    `equivalence_margin(run_scores(records["l2"].scores), run_scores(records["goal_tutoring_penalty"].scores))`.
# 2. **A longer window for C9.** Predict C9's verdict over the last 50 episodes instead of 10, then check:
#    `c9_as_stated(records["goal_tutoring_penalty"], records["no_regularization"], 50)[0].verdict`.
# 3. **A quick run.** Run this notebook with `profile="quick"` (5 runs x 10 episodes; `make reproduce PROFILE=quick
#    ONLY=06` writes it to `build/executed/quick/`). Predict C11's verdict (dropout minus L1; the paper: -54 points).
#
# <details><summary>Worked answers (open after predicting)</summary>
#
# 1. **0.26 points, and not reproduced** (full). The pooled score_avg is (3.4 + 1.8) / 2 = 2.6 %, a tenth of it 0.26.
#    L2 minus L1 is +1.6 [+1.2, +2.1]: L2 is *better*, the interval lies wholly above 0, the opposite of "worse".
#    (In the paper's world, at 59 %, the margin would be about 6 points.)
# 2. **The same sign** (full, first world: the near-a-hand difference stays below 0 over 50 episodes, so C9, as
#    the paper states it, stays *reproduced*). What the window changes is the size of the effect, not its sign; C9b,
#    our own question whether the sharpening is larger near the hands than away from them, is a second row and
#    decides nothing about C9.
# 3. **Not reproduced, and dropout no worse than L1.** The 10 quick episodes are the annealing phase. As a
#    stand-in, the full records' runs 0-4 over their first 10 episodes give dropout 2.7 % and L1 2.4 %: C11 +0.3
#    [-0.6, +1.1], holding 0 and excluding the paper's -54, *not reproduced* by the rule. Dropout's harm, where it
#    shows (the full run: 1.3 % against L1's 1.8 %), comes later, once the policies settle.
#
# </details>

# %% [markdown]
# ## What we found
#
# Computed from the records above by `regularization_findings` (`famula_lib/experiments/findings.py`), on the same
# readings and rules as the tables.

# %%
display(Markdown(regularization_findings(records, last=last)))

# %%
from famula_lib.artifact.notebook import provenance

provenance(profile)
