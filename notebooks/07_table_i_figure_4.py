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
# # 07 · Table I, Figure 4 and `paper_results.md`
#
# > *"Table I lists results for different combinations of reward signals, exploration strategies and network
# > regularizations. [...] score_max denotes the peak performance when selecting the best model among the 25 runs of
# > the experiment, while score_avg denotes the performance averaged over all of the 25 experiment runs. [...]
# > sigma_avg denotes the standard deviation over all 25 runs."*
#
# This notebook gathers the records of every setting (training them first where they are missing), builds Table I
# in both readings, Figure 4, the claims' verdicts, the sensitivity study under the paper's open choices, and writes
# `paper_results.md` (for the full profile; other profiles write `build/paper_results_<profile>.md`).
#
# **Which episodes a run's score covers** is not said in the paper. Our choice: the mean of the run's last 10
# episodes (`last` below; the raw per-episode records are kept, so another choice is one parameter away).

# %% tags=["parameters"]
profile = "quick"  # smoke | quick | teach | full (teach reads the committed records here, as full does)
seed = 0
last = 10  # a run's Table I score: the mean of its last `last` episodes

# %%
from famula_lib.artifact.notebook import check_parameters

params = check_parameters(globals(), profile=str, seed=int, last=int)

# %%
import json
import time

import matplotlib.pyplot as plt
from IPython.display import Markdown, display

from famula_lib.artifact.notebook import provenance
from famula_lib.experiments.reading.claims import CLAIMS_HEADER, EXTRA_CLAIMS_HEADER, claims_rows, outside_table_claims
from famula_lib.experiments.runs.records import REPO_ROOT, RESULTS_DIR, run_setting
from famula_lib.experiments.registry.settings import (
    BEST,
    SENSITIVITY_PROFILE,
    SETTINGS,
    get_protocol,
    records_profile,
    variant_setting,
)
from famula_lib.experiments.paper.paper_results import paper_results_path, paper_results_sections
from famula_lib.experiments.reading.plots import figure_4, figure_4_names, figure_path
from famula_lib.experiments.reading.tables import (
    SENSITIVITY_VARIANTS,
    TABLE_I_HEADER,
    markdown_table,
    table_i_rows,
    wall_seconds,
)
from famula_lib.world.policies import RandomPolicy, ScriptedPolicy, evaluate_policy

reads = records_profile(profile)  # teach trains only notebooks 04-06's small records, and reads the committed ones here
protocol = get_protocol(reads)
start = time.perf_counter()
records = {name: run_setting(name, reads, seed=seed) for name in SETTINGS}
print(protocol, f"records ready in {time.perf_counter() - start:.0f} s")

# %% [markdown]
# ## The answer
#
# One screen, computed from the committed records (it also opens `paper_results.md`, the README and notebook 00):
# each claim of the paper with the paper's number, ours with the paper's literal learner in the chosen world, and
# ours at the paper's scale (a replay of 100,000, 25 runs x 100 episodes, pre-registered in
# `docs/preregistration.md`). A setting of the paper-scale table still training reads *pending*.

# %%
from famula_lib.experiments.paper.answer import answer_screen, write_answer

screen = answer_screen(last=last)
display(Markdown(screen))

# %% [markdown]
# ## Table I at the paper's scale
#
# The same settings as the paper, with the paper's learner except for one open choice, a replay of the last 100,000
# transitions instead of 1500, at the full protocol. The claims are judged in the relative reading first (the effect
# as a fraction of the baseline setting's level, against the paper's own fraction), then in the absolute one; C8
# and C9 as the paper states them. These are committed records: every profile shows them as they are.

# %%
from famula_lib.experiments.studies import memory_axis, paper_scale
from famula_lib.experiments.paper.paper_scale_report import (
    FIGURE_4_SCALE,
    MEMORY_FIGURE,
    memory_markdown,
    paper_scale_markdown,
    peer_markdown,
)

display(Markdown("\n".join(paper_scale_markdown(last=last, figure_links=False)[2:] + peer_markdown(last=last))))
scale = paper_scale.paper_scale_records()
if paper_scale.BEST in scale:
    fig = figure_4({**scale, "random": paper_scale.random_records()}, paper_scale.BEST,
                   "drive_50mN, replay 100,000, full")["best"]
    fig.savefig(figure_path(FIGURE_4_SCALE, profile), dpi=120)
    plt.show()

# %% [markdown]
# ### Is it our code? Is it our world? Beyond the paper
#
# Three sections of `paper_results.md` ask whose answer this is (our code's: our learner configured as a trusted DQN,
# and the ladder from it to the paper's configuration; our world's: every claim at every point where the paper's
# learner learns) and what the familiarised networks are good for (setting the clock, notebook 09). Their figures:

# %%
from famula_lib.experiments.paper.paper_results import robustness_figures

for name, fig in robustness_figures(last=last).items():
    fig.savefig(figure_path(name, profile), dpi=110)
plt.show()

# %% [markdown]
# ### The memory axis
#
# Which replay do the paper's levels need? The best setting at replays of 1500 (the paper's "last 1500 time-steps")
# to 100,000, on the map's seed, beside the random policy's band.

# %%
display(Markdown("\n".join(memory_markdown(last=last, figure_links=False)[2:])))
fig = memory_axis.memory_figure(memory_axis.memory_rows(last=last), memory_axis.memory_random(last=last))
fig.savefig(figure_path(MEMORY_FIGURE, profile), dpi=120)
plt.show()

# %% [markdown]
# ## Table I in the first world

# %%
display(Markdown(markdown_table(TABLE_I_HEADER, table_i_rows(records, last))))

# %% [markdown]
# ## Figure 4
#
# > *"Evaluation of the systems score after every training episode with goal derived, tutoring and penalty rewards in
# > combination with Boltzmann exploration strategy and L1 regularization of the network. The shaded area corresponds
# > one standard deviation from the average across 25 evaluation runs."*

# %%
names = figure_4_names("plausible")
for panel, fig in figure_4(records, BEST, f"plausible, {profile}").items():
    fig.savefig(figure_path(names[panel], profile), dpi=120)
    plt.show()

# %% [markdown]
# ## The claims
#
# Each claim's verdict follows its rule, stated in `famula_lib/experiments/reading/verdicts.py` and in `paper_results.md`'s
# "Verdict rules" section; every row names the world of its records and its reading.

# %%
for measure in ("train", "greedy"):
    print(f"reading: {measure} episodes")
    display(Markdown(markdown_table(CLAIMS_HEADER, claims_rows(records, last, measure))))

# %% [markdown]
# ## Table I in the chosen world
#
# The first world (`plausible`, above) was fixed before any learning, and in it nothing learns. The learnability map
# of [notebook 08](08_learnability.ipynb) chose, by a rule written down before this table was measured, the world in
# which the paper's best setting comes closest to its 59 % while the random policy stays below 20 %: there the
# paper's literal learner (one update per environment step) runs every setting again, 25 runs x 100 episodes. The
# first world's numbers stay beside it as a second column group. Settings still training are named as pending, and a
# claim that needs one reads *not run*: nothing is filled in from another world.

# %%
from famula_lib.experiments.paper.chosen_world_report import chosen_world_markdown, table_i_findings
from famula_lib.experiments.studies.learnability import chosen_world, chosen_world_records

display(Markdown("\n".join(chosen_world_markdown(records, reads, seed, last, figure_links=False)[2:])))

# %% [markdown]
# ### Figure 4 in the chosen world
#
# The same two panels as Figure 4 above, from the chosen world's records (settings still pending are left out):
# the best setting in both readings against the paper's 59 % and the random policy's band, then every setting.

# %%
world = chosen_world()
if world is not None:  # before the rule's choice is final there is no chosen world to draw
    chosen_records, _ = chosen_world_records(world, reads, seed)
    names = figure_4_names(world)
    for panel, fig in figure_4(chosen_records, BEST, f"{world}, {profile}").items():
        fig.savefig(figure_path(names[panel], profile), dpi=120)
        plt.show()

# %% [markdown]
# ### The search in the chosen world
#
# The paper tuned its model "by a combination of manual optimization and randomized grid search". In the chosen
# world, Optuna searched the learner's open choices (learning rate, gamma, tau, the temperature's start and end, the
# train frequency, the loss) on seeds of its own, pruning trials that fall below the median of earlier ones. Its
# choice is *not* used by Table I above, whose runs began before it (`famula_lib/experiments/studies/optuna_search.py`).

# %%
from famula_lib.experiments.paper.chosen_world_report import search_markdown
from famula_lib.experiments.studies.optuna_search import load_summary, summary_figure

search_summary = load_summary(world) if world is not None else None
if search_summary is not None:
    summary_figure(search_summary).savefig(figure_path(f"optuna_{world}.png", profile), dpi=120)
    plt.show()
if world is not None:
    display(Markdown("\n".join(search_markdown(world, figure_links=False)[2:])))

# %% [markdown]
# ## A trained agent, played greedily
#
# The best and the median run (by their last 10 training episodes) of the paper's best setting in the chosen world,
# after training: one episode each, greedily (eq. 9, no exploration, no learning), from the same start, with the time
# and the running score drawn on every frame; and where each fingertip went beside the random policy from that start.

# %%
from famula_lib.experiments.studies.trained_agent import show_agents

agents_text, gifs, occupancy = show_agents(chosen_world() or "drive_50mN", reads, (BEST, "goal"), figures=profile)
display(Markdown(agents_text + "".join(f"\n\n![{g.stem}](../../{g.relative_to(REPO_ROOT)})" for g in gifs)))
if occupancy is not None:
    occupancy.savefig(figure_path("trained_agent_occupancy.png", profile), dpi=120)
    plt.show()

# %% [markdown]
# ## Sensitivity to the paper's open choices
#
# The same settings under a smaller profile, once as the paper describes them (replay of the last 1500 transitions)
# and once with a replay of 100,000 transitions, the open choice that an outside pilot found to change learning most.

# %%
sens_profile = SENSITIVITY_PROFILE[reads]
learners = [n for n, s in SETTINGS.items() if s.learner]
sensitivity = {
    variant: {n: run_setting(variant_setting(n, variant), sens_profile, seed=seed) for n in learners}
    for variant in SENSITIVITY_VARIANTS
}
for variant, recs in sensitivity.items():
    print(f"{variant} ({sens_profile}):")
    display(Markdown(markdown_table(CLAIMS_HEADER, claims_rows(recs, last, "train"))))

# %% [markdown]
# ## Claims measured outside Table I
#
# C2 and C3 come from notebook 03's measurements (`results/<profile>/q_network.json`; their verdicts are recomputed
# here from its per-run numbers by the rules of `famula_lib/experiments/reading/verdicts.py`), C8 and C9 from the records'
# position histograms and Q-value entropies (notebooks 05 and 06).

# %%
qn_path = RESULTS_DIR / reads / "q_network.json"
qn = json.loads(qn_path.read_text()) if qn_path.exists() else None
extra = outside_table_claims(records, qn, first=min(10, protocol.episodes), last=last, best=BEST)
display(Markdown(markdown_table(EXTRA_CLAIMS_HEADER, [r.row() for r in extra])))

# %% [markdown]
# ## `paper_results.md`
#
# It opens with a reproducibility summary and the learnability map of [notebook 08](08_learnability.ipynb) (the world
# in which the paper's learner can learn, chosen by a rule stated before Table I runs there); then the first world's
# Table I as above.

# %%
calibration = {
    "uniformly random": evaluate_policy(lambda s: RandomPolicy(s), protocol.calibration_episodes, seed,
                                        protocol.steps_per_episode),
    "scripted (true state)": evaluate_policy(lambda s: ScriptedPolicy(), protocol.calibration_episodes, seed,
                                             protocol.steps_per_episode),
}
search_path = RESULTS_DIR / "search" / "summary.json"
search_rows = json.loads(search_path.read_text()) if search_path.exists() else []
# its sections in reading order: the answer, the summary, the map, the paper's scale, the chosen world, the first world
sections = paper_results_sections(records, reads, provenance(profile), calibration, extra, sensitivity, search_rows,
                                  wall_seconds(records), last, seed=seed, screen=screen)
text = "\n".join(sections)
if profile == "full":  # the README opens with the same screen
    write_answer(REPO_ROOT / "README.md", screen)
target = paper_results_path(profile)  # paper_results.md for the full profile, build/paper_results_<profile>.md else
target.parent.mkdir(parents=True, exist_ok=True)
target.write_text(text)
print(f"wrote {target.relative_to(REPO_ROOT)} ({len(text.splitlines())} lines)")

# %% [markdown]
# ## What we found

# %%
display(Markdown(table_i_findings(records, reads, seed, last)))

# %% [markdown]
# ## Exercises: predict, then run
#
# Write your prediction down first, then check. 1 and 2 read records already loaded (seconds); 3 trains.
#
# 1. **Which episodes count?** The paper does not say which episodes a run's score covers; we take the last 10.
#    *Predict:* with `last = 1`, does Table I's best setting move up or down, and do the verdicts change? *Check:*
#    `display(Markdown(markdown_table(TABLE_I_HEADER, table_i_rows(records, 1))))`, and the claims with
#    `claims_rows(records, 1, "train")`.
# 2. **Train or greedy?** Figure 4 plots both readings of the best setting. *Predict:* in the chosen world, is the
#    greedy reading above or below the random policy's score? *Check:* the "chosen world: greedy avg" column above,
#    against the random row; then notebook 08's section on what the score measures.
# 3. **One update every 4 steps.** The first world's Table I was trained with `train_frequency = 4`. *Predict:* in the
#    chosen world, does the best setting still beat the random policy with one update every 4 steps? *Check:* the
#    map's `tf4` records (notebook 08, "train frequency" rows), or train it: `python -m famula_lib train --world
#    drive_50mN --profile map --variant tf4 --setting goal_tutoring_penalty` (about 40 min on one core).
#
# <details><summary>Worked answers</summary>
#
# 1. In the first world the scores barely move: every setting stays within a point or two of the random
#    policy's, since nothing there is learning, and with one episode per run each interval widens (one episode is a
#    noisier estimate of the same level), so more claims read *inconclusive*. In the chosen world the training
#    score of a learning setting varies more from episode to episode, so its last episode alone can sit several
#    points above or below its mean over ten; a verdict that holds only for one choice of `last` is not a robust one. 2. Below or at the
#    random policy in every learnable world of the map: the greedy networks do not hold the policy that the training
#    episodes show (notebook 08). 3. No: at 50 and 75 mN the tf4 learner ends below the random policy (3.0 % and
#    6.0 %, map records), which is why the map's learner makes one update per step.
#
# </details>

# %%
provenance(profile)
