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
# # 08 · Table I and Figure 4
#
# > *"Table I lists results for different combinations of reward signals, exploration strategies and network
# > regularizations. [...] score_max denotes the peak performance when selecting the best model among the 25 runs of
# > the experiment, while score_avg denotes the performance averaged over all of the 25 experiment runs. [...]
# > sigma_avg denotes the standard deviation over all 25 runs."*
#
# Notebooks 05-07 took Table I apart, one question each. Here it is whole: the answer to every claim, Table I in the
# two setups that ran it at the paper's protocol (25 runs x 100 episodes), Figure 4, and a trained agent played.
# Everything else the records say (the first world's table, the sensitivity study, the search, the peer, the
# memory axis, "is it our code?", "is it our world?") is in `paper_results.md`, which this notebook writes.
#
# **The two setups.** Both run in `drive_50mN`, the world the learnability map ([notebook 04](04_learnability.ipynb))
# chose by a rule fixed in advance. *The paper's learner* remembers the last 1500 steps, as the paper says; *the
# long memory* is the same learner remembering the last 100,000 (the one open choice we changed, pre-registered).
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
from famula_lib.experiments.paper.answer import answer_screen, write_answer
from famula_lib.experiments.paper.paper_results import paper_results_path, paper_results_sections
from famula_lib.experiments.paper.report_figures import save_report_figures
from famula_lib.experiments.paper.summary import findings
from famula_lib.experiments.reading.claims import outside_table_claims
from famula_lib.experiments.reading.plots import figure_4, figure_4_names, figure_path
from famula_lib.experiments.reading.tables import (
    SENSITIVITY_VARIANTS,
    TABLE_I_HEADER,
    markdown_table,
    table_i_rows,
    wall_seconds,
)
from famula_lib.experiments.registry.settings import (
    BEST,
    SENSITIVITY_PROFILE,
    SETTINGS,
    get_protocol,
    records_profile,
    variant_setting,
)
from famula_lib.experiments.runs.records import REPO_ROOT, RESULTS_DIR, run_setting
from famula_lib.experiments.studies import paper_scale
from famula_lib.experiments.studies.learnability import chosen_world, chosen_world_records
from famula_lib.world.policies import RandomPolicy, ScriptedPolicy, evaluate_policy

reads = records_profile(profile)  # teach trains only notebooks 05-07's small records, and reads the committed ones here
protocol = get_protocol(reads)
start = time.perf_counter()
records = {name: run_setting(name, reads, seed=seed) for name in SETTINGS}  # the first world's Table I
world = chosen_world()  # the learnability map's choice (None before the rule's choice is final)
literal = chosen_world_records(world, reads, seed)[0] if world is not None else {}
scale = {**paper_scale.paper_scale_records(), "random": paper_scale.random_records()}
print(protocol, f"records ready in {time.perf_counter() - start:.0f} s")

# %% [markdown]
# ## The answer
#
# One screen, computed from the committed records (it also opens `paper_results.md`, the README and notebook 00):
# each claim of the paper with the paper's number and ours in both setups. A cell is the effect as a fraction of its
# baseline with a 95 % interval, then the verdict by a rule written down before the records it judges.

# %%
screen = answer_screen(last=last)
display(Markdown(screen))

# %% [markdown]
# ## Table I, the long memory
#
# Table I as the paper prints it (score_max, score_avg, sigma_avg over 25 runs), with the same three numbers for our
# runs in two readings: *train*, the score of the training episodes (the paper's reading), and *greedy*, the same
# network played with learning and exploration off after each episode.

# %%
display(Markdown(markdown_table(TABLE_I_HEADER, table_i_rows(scale, last))))

# %% [markdown]
# ## Figure 4, the long memory
#
# > *"Evaluation of the systems score after every training episode with goal derived, tutoring and penalty rewards in
# > combination with Boltzmann exploration strategy and L1 regularization of the network. The shaded area corresponds
# > one standard deviation from the average across 25 evaluation runs."*
#
# First the paper's own panel, the paper's best configuration in both readings against the paper's 59 % and the random policy's
# band; then every setting in a panel of its own, each with the paper's level for that setting.

# %%
figs = figure_4(scale, BEST, "drive_50mN, replay 100,000, full")
figs["best"].savefig(figure_path("figure_4_drive_50mN_replay100k.png", profile), dpi=120)
figs["all"].savefig(figure_path("figure_4_all_drive_50mN_replay100k.png", profile), dpi=120)
plt.show()

# %% [markdown]
# ## Table I and Figure 4, the paper's learner
#
# The same table and figure with the paper's memory of 1500 steps. A setting still training would read *pending*;
# nothing is filled in from another world.

# %%
if literal:
    display(Markdown(markdown_table(TABLE_I_HEADER, table_i_rows(literal, last))))
    names = figure_4_names(world)
    for panel, fig in figure_4(literal, BEST, f"{world}, {profile}").items():
        fig.savefig(figure_path(names[panel], profile), dpi=120)
    plt.show()

# %% [markdown]
# ## A trained agent, played greedily
#
# The best and the median run (by their last 10 training episodes) of the paper's best setting, the paper's learner,
# after training: one episode each, greedily (eq. 9, no exploration, no learning), from the same start, with the time
# and the running score drawn on every frame; and where each fingertip went beside the random policy from that start.

# %%
from famula_lib.experiments.studies.trained_agent import show_agents

agents_text, gifs, occupancy = show_agents(world or "drive_50mN", reads, (BEST, "goal"), figures=profile)
display(Markdown(agents_text + "".join(f"\n\n![{g.stem}](../../{g.relative_to(REPO_ROOT)})" for g in gifs)))
if occupancy is not None:
    occupancy.savefig(figure_path("trained_agent_occupancy.png", profile), dpi=120)
    plt.show()

# %% [markdown]
# ## `paper_results.md`
#
# The report, written from the same records: the answer, a reproducibility summary, the learnability map, Table I in
# both setups with every claim in both readings, the first world's Table I, the sensitivity study, the search, the
# peer (Stable-Baselines3's DQN), the memory axis and the records' provenance. Its figures are saved here, not
# drawn. The first world's Table I and the sensitivity study are read (or trained, where missing) first.

# %%
sens_profile = SENSITIVITY_PROFILE[reads]
learners = [n for n, s in SETTINGS.items() if s.learner]
sensitivity = {
    variant: {n: run_setting(variant_setting(n, variant), sens_profile, seed=seed) for n in learners}
    for variant in SENSITIVITY_VARIANTS
}
qn_path = RESULTS_DIR / reads / "q_network.json"  # notebook 03's measurements: C2 and C3
qn = json.loads(qn_path.read_text()) if qn_path.exists() else None
extra = outside_table_claims(records, qn, first=min(10, protocol.episodes), last=last, best=BEST)
calibration = {
    "uniformly random": evaluate_policy(lambda s: RandomPolicy(s), protocol.calibration_episodes, seed,
                                        protocol.steps_per_episode),
    "scripted (true state)": evaluate_policy(lambda s: ScriptedPolicy(), protocol.calibration_episodes, seed,
                                             protocol.steps_per_episode),
}
search_path = RESULTS_DIR / "search" / "summary.json"
search_rows = json.loads(search_path.read_text()) if search_path.exists() else []
sections = paper_results_sections(records, reads, provenance(profile), calibration, extra, sensitivity, search_rows,
                                  wall_seconds(records), last, seed=seed, screen=screen)
text = "\n".join(sections)
if profile == "full":  # the README opens with the same screen
    write_answer(REPO_ROOT / "README.md", screen)
target = paper_results_path(profile)  # paper_results.md for the full profile, build/paper_results_<profile>.md else
target.parent.mkdir(parents=True, exist_ok=True)
target.write_text(text)
saved = save_report_figures(records, profile, world, last)
print(f"wrote {target.relative_to(REPO_ROOT)} ({len(text.splitlines())} lines) and {len(saved)} of its figures")

# %% [markdown]
# ## Is it our world?
#
# The world `drive_50mN` was one choice of a constant the paper does not give, and the memory of 100,000 steps a
# named deviation. The multiverse reads every claim again at every point of the learnability map where the paper's
# learner learns (a rule committed before its records: `docs/preregistration.md`), 10 runs x 100 episodes at each new
# point. Each panel is one claim: its effect with a 95 % interval at every point, the paper's effect dashed. The
# verdict across the points comes first; then the same, read at each memory apart.

# %%
from famula_lib.experiments.paper.multiverse_report import by_memory, multiverse_answer, multiverse_figure, points_with_records

points = points_with_records()
display(Markdown(f"{multiverse_answer(points)}\n\n{by_memory(points)}"))
multiverse_figure(points)
plt.show()

# %% [markdown]
# ## What we found
#
# The verdicts are the answer screen's own (the same cells, grouped), so this list, the README and the report's
# summary cannot disagree.

# %%
display(Markdown(findings(last=last)))

# %% [markdown]
# ## Exercises: predict, then run
#
# Write your prediction down first, then check. 1 and 2 read records already loaded (seconds); 3 trains.
#
# 1. **Which episodes count?** The paper does not say which episodes a run's score covers; we take the last 10.
#    *Predict:* with `last = 1`, does the long memory's best setting move up or down, and by more or less than its
#    sigma? *Check:* `display(Markdown(markdown_table(TABLE_I_HEADER, table_i_rows(scale, 1))))`.
# 2. **Train or greedy?** *Predict:* for the paper's learner (memory of 1500), is the paper's best configuration's greedy reading
#    above or below the random policy's score? *Check:* the "greedy avg" column of its Table I against the random
#    row, then `figure_4(literal, BEST, "mine")["best"]`.
# 3. **One update every 4 steps.** The first world's Table I was trained with `train_frequency = 4`. *Predict:* in
#    `drive_50mN`, does the paper's best configuration still beat the random policy with one update every 4 steps? *Check:* the
#    map's `tf4` records (notebook 04, "train frequency" rows), or train it: `python -m famula_lib train --world
#    drive_50mN --profile map --variant tf4 --setting goal_tutoring_penalty` (about 40 min on one core).
#
# <details><summary>Worked answers</summary>
#
# 1. A learning setting's training score varies from episode to episode, so its last episode alone can sit several
#    points above or below its mean over ten, and with one episode per run each interval widens. A verdict that holds
#    only for one choice of `last` is not a robust one.
#
# 2. Below the random policy: the greedy networks of the paper's learner do not hold the policy that its training
#    episodes show. With so short a memory the network keeps re-adapting inside each episode (notebook 04, "what the
#    score measures").
#
# 3. No: at 50 and 75 mN the tf4 learner ends below the random policy (3.0 % and 6.0 %, map records), which is why
#    the map's learner makes one update per step.
#
# </details>

# %%
provenance(profile)
