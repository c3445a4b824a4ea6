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

from famula_lib.experiments.experiment import get_protocol, run_setting
from famula_lib.experiments.plots import figure_path, heatmap_figure, section_curves
from famula_lib.experiments.report import coverage, coverage_claim, section_tables

protocol = get_protocol(profile)
names = ["goal_tutoring_penalty", "epsilon_greedy", "random"]
records = {n: run_setting(n, profile, seed=seed) for n in names}
print(protocol)

# %% [markdown]
# ## Learning curves and Table I rows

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
# episode). The heatmaps sum the first 10 episodes (the annealing phase) over all runs; *coverage* is the fraction of
# the 64 cells a run visited at all in that phase.

# %%
first = min(10, protocol.episodes)
maps = {records[n].setting.label: records[n].positions[:, :first].sum(axis=(0, 1)) for n in names}
fig = heatmap_figure(maps, f"fingertip positions, first {first} training episodes ({profile})")
fig.savefig(figure_path("exploration_heatmaps.png", profile), dpi=120)
plt.show()
cov = {n: coverage(records[n].positions, first) for n in names}
for n in names:
    print(f"{records[n].setting.label:50s} coverage {cov[n].mean():.2f} +- {cov[n].std():.2f}")
c8, v8 = coverage_claim(records["epsilon_greedy"], records["goal_tutoring_penalty"], first)
print(f"C8 epsilon-greedy minus Boltzmann coverage: {c8.difference:+.3f} [{c8.ci_low:+.3f}, {c8.ci_high:+.3f}]"
      f" -> {v8} (paper: epsilon-greedy explores a more limited area)")

# %%
from famula_lib.artifact.notebook import provenance

provenance(profile)
