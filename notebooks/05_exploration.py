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
# # 05 · Exploration strategy (Section V-B)
#
# > *"The exploration factor epsilon is initially set to 1 and linearly decays to 0.01 within the first 10 episodes
# > of training."* Boltzmann exploration (eq. 10) draws actions from softmax((Q - Q_max) / T), T annealed over the
# > first 10 episodes. The printed eq. 10 puts the division by T outside the exponential, which would make the
# > temperature cancel out; we read it as the softmax with temperature (`famula_lib/learner/exploration.py`).
#
# > *"the Boltzmann exploration scheme clearly outperforms the epsilon-greedy exploration strategy in this setting.
# > One observation from visually inspecting the simulation is that epsilon-greedy explores only a limited area of the
# > operation space because actions are contradictory and selecting them randomly cancels their effect in average."*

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
from famula_lib.experiments.findings import exploration_findings
from famula_lib.experiments.plots import figure_path, heatmap_figure, section_curves
from famula_lib.experiments.claims import area_holding, c8_limited_area
from famula_lib.experiments.report import section_tables

protocol = get_protocol(profile)
names = ["goal_tutoring_penalty", "epsilon_greedy", "random"]
records = {n: run_setting(n, profile, seed=seed) for n in names}
print(protocol)

# %% [markdown]
# ## Learning curves and Table I rows
#
# Mean +- one standard deviation over runs; the grey band is the random policy, the dashed lines the paper's
# score_avg (named at the top edge when they lie above our range; the right-hand panel is the paper's 0-100 scale).

# %%
fig = section_curves(records, f"exploration: training score per episode ({profile})")
fig.savefig(figure_path("exploration_curves.png", profile), dpi=120)
plt.show()
tables = section_tables(records, "V-B")
display(Markdown(tables["table"]))
for measure in ("train", "greedy"):
    print(f"reading: {measure} episodes")
    display(Markdown(tables[measure]))

# %% [markdown]
# ## Where does each scheme take the fingertip during the first 10 episodes?
#
# Every training step adds the fingertip's position to an 8 x 8 histogram of the operating area (per run and
# episode). The heatmaps sum the first 10 episodes (the annealing phase) over all runs, each panel as a fraction of
# its steps, all on one colour scale. C8 is judged on the share of the 64 cells that holds 90 % of a run's visits
# in that phase: it falls when the visits gather in part of the area (every run visits every cell at least once, so
# coverage cannot show a limited area). A tenth less area is the smallest effect that counts
# (`famula_lib/experiments/claims.py`, `c8_limited_area`).

# %%
first = min(10, protocol.episodes)
maps = {records[n].setting.label: records[n].positions[:, :first].sum(axis=(0, 1)) for n in names}
fig = heatmap_figure(maps, f"fingertip positions, first {first} training episodes ({profile})")
fig.savefig(figure_path("exploration_heatmaps.png", profile), dpi=120)
plt.show()
area = {n: area_holding(records[n].positions, 0.9, first) for n in names}
for n in names:
    print(f"{records[n].setting.label:50s} share of the area holding 90 % of the visits {area[n].mean():.2f} +- "
          f"{area[n].std():.2f}")
c8 = c8_limited_area(records["epsilon_greedy"], records["goal_tutoring_penalty"], first)
print(f"{c8.id}: {c8.evidence} -> {c8.verdict} (paper: epsilon-greedy explores only a limited area)")

# %% [markdown]
# ## Exercises: predict, then run
#
# Write your prediction down first, then check; 1 and 2 take seconds on the records loaded above, 3 trains. The
# claims' rules are in [famula_lib/experiments/claims.py](../famula_lib/experiments/claims.py), the schedules in
# [famula_lib/learner/exploration.py](../famula_lib/learner/exploration.py).
#
# 1. **When to look.** C8 compares the area that holds 90 % of the visits in the first 10 episodes. Predict its
#    verdict over the first 3 episodes only, then check:
#    `c8_limited_area(records["epsilon_greedy"], records["goal_tutoring_penalty"], 3).verdict`.
# 2. **The two schedules.** Predict epsilon after 5 episodes and after 50:
#    `from famula_lib.learner.exploration import Exploration`, then
#    `[Exploration("epsilon_greedy", 1.0, 0.01, 10.0).parameter(e) for e in (5, 50)]`. Then the Boltzmann temperature
#    at the same episodes (`"boltzmann"`, same numbers).
# 3. **A quick run.** Run this notebook with `profile="quick"` (5 runs x 10 episodes; `make reproduce PROFILE=quick
#    ONLY=05` writes it to `build/executed/quick/`). Predict C7's verdict (Boltzmann minus epsilon-greedy; the paper:
#    +20 points) and whether the two schemes' curves separate.
#
# <details><summary>Worked answers (open after predicting)</summary>
#
# 1. **Not reproduced** (full, first world). At the start both schemes explore almost uniformly (epsilon and T near
#    1: a random action, or a softmax of nearly equal values), so their fingertips wander alike over the whole area,
#    and 90 % of the visits need nearly every cell in both; over 3 episodes there are also fewer steps per
#    histogram. The verdict can depend on the window, which is why the window (10 episodes, the annealing phase) was
#    fixed before the runs.
# 2. **0.505 and 0.01, the same for T.** Both fall linearly from 1 to 0.01 over the first 10 episodes (halfway after
#    5: 1 - 0.99 x 5/10) and stay at 0.01 after. The schemes differ in what the number does, not in its schedule:
#    epsilon is a chance of a uniform action, T a scale against the differences of the Q-values.
# 3. **Not reproduced, no separation.** The 10 quick episodes are the annealing phase. As a stand-in, the full
#    records' runs 0-4 over their first 10 episodes give 2.4 % (Boltzmann) and 2.1 % (epsilon-greedy), C7 +0.3
#    [-0.4, +1.0]: the interval holds 0 and excludes the paper's +20, *not reproduced* by the rule.
#
# </details>

# %% [markdown]
# ## What we found
#
# Computed from the records above by `exploration_findings` (`famula_lib/experiments/findings.py`), on the same
# readings and rules as the tables.

# %%
display(Markdown(exploration_findings(records, first=first)))

# %%
from famula_lib.artifact.notebook import provenance

provenance(profile)
