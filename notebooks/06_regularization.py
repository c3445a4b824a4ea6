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

from famula_lib.experiments.experiment import get_protocol, run_setting
from famula_lib.experiments.plots import entropy_figure, figure_path, section_curves
from famula_lib.experiments.report import entropy_claim, run_means, section_tables

protocol = get_protocol(profile)
names = ["goal_tutoring_penalty", "no_regularization", "l2", "dropout"]
records = {n: run_setting(n, profile, seed=seed) for n in names}
print(protocol)

# %% [markdown]
# ## Learning curves, Table I rows, claims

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
c9, v9 = entropy_claim(records["goal_tutoring_penalty"], records["no_regularization"], last)
print(f"C9 entropy near a hand, L1 minus none: {c9.difference:+.3f} [{c9.ci_low:+.3f}, {c9.ci_high:+.3f}]"
      f" -> {v9} (paper: L1 sharpens Q-values in opportunistic states)")

# %%
from famula_lib.artifact.notebook import provenance

provenance(profile)
