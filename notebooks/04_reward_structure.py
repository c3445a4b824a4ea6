# %% [markdown]
# # 04 · Reward structure (Section V-A)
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
# defined there); all use Boltzmann exploration and L1 regularisation, the paper's best configuration. Each is trained
# under the profile's protocol (the paper: 25 runs x 100 episodes x 1500 steps), or loaded when its records exist.

# %% tags=["parameters"]
profile = "quick"  # smoke | quick | full
seed = 0  # the settings' seed; every run's streams derive from (seed, run)

# %%
from famula_lib.artifact.notebook import check_parameters

params = check_parameters(globals(), profile=str, seed=int)

# %%
import matplotlib.pyplot as plt
from IPython.display import Markdown, display

from famula_lib.experiments.experiment import get_protocol, run_setting
from famula_lib.experiments.plots import figure_path, section_curves
from famula_lib.experiments.report import section_tables

protocol = get_protocol(profile)
names = ["goal", "goal_tutoring", "goal_tutoring_penalty", "random"]
records = {n: run_setting(n, profile, seed=seed) for n in names}
print(protocol)

# %% [markdown]
# ## Learning curves
#
# The score after every training episode (the percentage of its steps in which a hand moved), mean +- one standard
# deviation over runs; dotted lines: the paper's score_avg.

# %%
fig = section_curves(records, f"reward structure: training score per episode ({profile})")
fig.savefig(figure_path("reward_structure_curves.png", profile), dpi=120)
plt.show()

# %% [markdown]
# ## Table I rows of this section
#
# A run's score is the mean over its last 10 episodes (the paper does not say which episodes; see notebook 07), read
# on the training episodes and on the greedy evaluation episode played after each one.

# %%
tables = section_tables(records, "V-A")
display(Markdown(tables["table"]))

# %% [markdown]
# ## The paper's claims against our runs
#
# Verdict rules (`famula_lib/experiments/report.py`): *reproduced* when our 95 % bootstrap interval of the difference excludes 0
# on the paper's side and reaches the paper's difference; *direction only* when it excludes 0 on the paper's side but
# falls short of the paper's difference; *not reproduced* when it excludes 0 on the other side or excludes the paper's
# own difference; *inconclusive* otherwise.

# %%
for measure in ("train", "greedy"):
    print(f"reading: {measure} episodes")
    display(Markdown(tables[measure]))

# %%
from famula_lib.artifact.notebook import provenance

provenance(profile)
