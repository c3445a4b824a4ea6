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
# # 06 · Exploration strategy (Section V-B)
#
# > *"The exploration factor epsilon is initially set to 1 and linearly decays to 0.01 within the first 10 episodes
# > of training."* Boltzmann exploration (eq. 10) draws actions from softmax((Q - Q_max) / T), T annealed over the
# > first 10 episodes. The printed eq. 10 puts the division by T outside the exponential, which would make the
# > temperature cancel out; we read it as the softmax with temperature (`famula_lib/learner/exploration.py`).
#
# > *"the Boltzmann exploration scheme clearly outperforms the epsilon-greedy exploration strategy in this setting.
# > One observation from visually inspecting the simulation is that epsilon-greedy explores only a limited area of the
# > operation space because actions are contradictory and selecting them randomly cancels their effect in average."*
#
# The two settings differ only in the exploration scheme; both use all three rewards and L1. As in notebook 05, the
# comparison is taught where the learner learns: the **chosen world** (`drive_50mN`) with the paper's literal learner,
# then with a **long memory** (a replay of 100,000), both committed records read in seconds at every profile
# (`famula_lib/experiments/paper/sections.py`). Then a trained agent of the chosen world **plays** in front of you, and the
# **first world** (`plausible`) comes last, as an aside you can train yourself.

# %% tags=["parameters"]
profile = "quick"  # smoke | quick | teach | full: what "train it yourself" shows (see the end)
seed = 0  # the seed of what this notebook trains
play_seed = 0  # the seed of the trained agent's two episodes: their start and its learner's random streams

# %%
from famula_lib.artifact.notebook import check_parameters

params = check_parameters(globals(), profile=str, seed=int, play_seed=int)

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
from famula_lib.experiments.reading.claims import area_holding
from famula_lib.experiments.reading.plots import figure_path, heatmap_figure, section_curves
from famula_lib.experiments.reading.relative import PRIMARY_READING
from famula_lib.experiments.reading.tables import section_tables

first = 10  # C8's window: the annealing phase, the first 10 training episodes
chosen, long_memory = section_groups("V-B")
groups = (chosen, long_memory)
for g in groups:
    print(f"{g.title}: {g.description}")

# %% [markdown]
# ## What we find
#
# Three bullets computed from the records (`section_bullets`, `famula_lib/experiments/paper/sections.py`), from the
# same cells as the README's answer table: the better scheme against the random policy, whether C7 and C8 hold, and
# what is left with learning off. Read which scheme ends higher, against the paper's "clearly outperforms".

# %%
display(Markdown(section_bullets(groups, "V-B")))

# %% [markdown]
# ## Learning curves and Table I rows
#
# Mean +- one standard deviation over runs; the grey band is the random policy, the dashed lines the paper's
# score_avg (named at the top edge when they lie above our range; the right-hand panel is the paper's 0-100 scale).
# Look at the first 10 episodes, where epsilon and T anneal, and at where the two curves end.

# %%
for g in groups:
    fig = section_curves(g.records, f"exploration, {g.title}: training score per episode")
    fig.savefig(figure_path(f"exploration_curves{g.figure_suffix}.png", profile), dpi=120)
    plt.show()
    display(Markdown(folded(f"Table I rows: {g.title}", section_tables(g.records, "V-B")["table"])))

# %% [markdown]
# ## The paper's claims, relative and absolute
#
# C7 in the relative reading (ours A / B - 1 against the paper's ratio) beside the absolute one (points), on both
# readings of the score; the rules are `famula_lib/experiments/reading/verdicts.py`'s (notebook 05 states them). C8 has no
# number in the paper: it is judged on the share of the 8 x 8 cells of the operating area that holds 90 % of a run's
# visits in the first 10 episodes, epsilon-greedy relative to Boltzmann, and a tenth less area is the smallest effect
# that counts (`c8_limited_area`). The table is the primary reading (relative, train), the README's own cells; the
# others (absolute, greedy, C8's numbers) are folded below it.

# %%
display(Markdown(section_answer_table(groups, "V-B")))
display(Markdown(folded("Every reading: relative and absolute, train and greedy, C8 as the paper states it",
                        PRIMARY_READING + "\n\n" + "\n\n".join(
                            f"**{g.title}, {m} reading**\n\n" + claims_markdown(g.records, "V-B", m)
                            for g in groups for m in ("train", "greedy"))
                        + "\n\n**C8 as the paper states it**\n\n" + extra_claims_markdown(groups, "V-B", first=first))))

# %% [markdown]
# ## Where does each scheme take the fingertip during the first 10 episodes?
#
# Every training step adds the fingertip's position to an 8 x 8 histogram of the operating area (per run and
# episode). The heatmaps sum the first 10 episodes (the annealing phase) over all runs, each panel as a fraction of
# its steps, all on one colour scale. A limited area would show as visits gathered in part of the grid; coverage
# alone cannot show it (every run visits every cell at least once), which is why C8 reads the share that holds 90 %
# of the visits.

# %%
maps = {f"{g.title}:\n{r.setting.label}": r.positions[:, :first].sum(axis=(0, 1))
        for g in groups for n, r in g.records.items() if n != "random"}
maps["Random policy (no learning)"] = chosen.records["random"].positions[:, :first].sum(axis=(0, 1))
fig = heatmap_figure(maps, f"fingertip positions, first {first} training episodes")
fig.savefig(figure_path("exploration_heatmaps_drive_50mN.png", profile), dpi=120)
plt.show()
for g in groups:
    for r in g.records.values():
        area = area_holding(r.positions, 0.9, first)
        print(f"{g.title:45s} {r.setting.label:50s} share of the area holding 90 % of the visits "
              f"{area.mean():.2f} +- {area.std():.2f}")

# %% [markdown]
# ## Play with a trained agent
#
# The sweep of the chosen world kept the trained networks of the best and of the median run of the paper's best
# setting (all three rewards, Boltzmann, L1; `results/drive_50mN/full/goal_tutoring_penalty/agents.pt`,
# `famula_lib/experiments/runs/agents.py` exports them, `famula_lib/experiments/studies/trained_agent.py` plays
# them). Below, the best run plays two episodes of 1500 steps from the same
# start (`reset(seed=play_seed)`): once **greedily with learning off** (argmax Q, the frozen network: what the
# *greedy* reading measures), once **greedily with learning on** (every transition stored and one update per step,
# as in training). `agents.pt` keeps the network only, so the second episode's replay starts empty and Adam's moments
# at zero; its updates begin after the config's `learning_starts` steps. Each frame's title gives the time and the
# score so far.
#
# **Predict first**: which of the two episodes ends with the higher score, and where in the episode do they part?
# Then run the next two cells; change `play_seed` (a parameter) and run them again.

# %%
from famula_lib.experiments.runs.agents import load_committed_agent
from famula_lib.experiments.studies.trained_agent import play_episode, play_figure, running_score_figure

agent = load_committed_agent(chosen.records["goal_tutoring_penalty"].meta["world"])
print(f"{agent.setting} in {agent.world}: the {agent.role} run (run {agent.run}); over its last 10 training episodes "
      f"{agent.train_score_last:.1f} %, in its greedy evaluations {agent.greedy_score_last:.1f} %")
plays = [play_episode(agent, "greedy", learning=False, seed=play_seed),
         play_episode(agent, "greedy", learning=True, seed=play_seed)]
for play in plays:
    play_figure(play)
    plt.show()

# %%
running_score_figure(plays, f"the {agent.role} run of {agent.setting} from reset(seed={play_seed}), two ways")
plt.show()
for play in plays:
    print(f"{play.label}: {play.score:.1f} % ({play.updates} updates)")

# %% [markdown]
# **Look at the last frames of the first episode** (learning off). The sentence below is computed from it
# (`parked_reading`, `famula_lib/experiments/studies/trained_agent.py`): where its running score peaked, how long no
# hand moved at the end, and where the fingertip stood meanwhile.

# %%
from famula_lib.experiments.studies.trained_agent import parked_reading

print(parked_reading(agent, plays[0]) or "In this episode the fingertip never stands still for long.")

# %% [markdown]
# One episode of one run is an example, not a measurement. The score reading (`famula_lib/experiments/studies/
# score_reading.py`) played every run's network after its last training episode, with its replay and optimiser state
# kept, one more episode from the same starts in four ways; what it found:

# %%
from famula_lib.experiments.studies.score_reading import first_reading, reading_summary

reading = first_reading(agent.world)
display(Markdown(reading_summary(reading) if reading else "No score reading is recorded in this world yet."))

# %% [markdown]
# ## Train it yourself, or the first world
#
# At profile `teach` this trains the two exploration schemes and the random policy here, 2 runs x 12 episodes each, in `drive_100mN`
# (the learnability map's fastest learner, the world of notebook 03's reference run) with a replay of 100,000 and
# the temperature annealed over 5 episodes (`famula_lib.experiments.registry.settings.TEACH`): minutes, and the curves leave
# the random band for good from episode 7-8 (measured with `reading.plots.leaves_band` on the teach records trained at b4a1517). At every other profile it shows the world we built first (notebook 01,
# `plausible`, one update every 4 steps), where at the full protocol every setting scores at the floor, at or below
# the random policy's level; notebook 04 tells how the chosen world replaced it. At `full` it reads the committed
# records, at `smoke` and `quick` it trains them small.

# %%
own = profile_group("V-B", profile, seed)
print(own.description)
fig = section_curves(own.records, f"exploration, {own.title}: training score per episode")
fig.savefig(figure_path(f"exploration_curves{own.figure_suffix}.png", profile), dpi=120)
plt.show()
display(Markdown(section_tables(own.records, "V-B")["table"]))
display(Markdown(section_bullets([own], "V-B")))

# %% [markdown]
# ## Exercises: predict, then run
#
# Write your prediction down first, then add a cell and check; 1 and 2 take seconds on the records loaded above, 3
# trains. The claims' rules are in [famula_lib/experiments/reading/verdicts.py](../famula_lib/experiments/reading/verdicts.py), the
# score of a run in [famula_lib/experiments/reading/statistics.py](../famula_lib/experiments/reading/statistics.py).
#
# 1. **When to look.** C8 compares the area that holds 90 % of the visits in the first 10 episodes. Predict its
#    verdict in the chosen world over the first 3 episodes only, then check:
#    `from famula_lib.experiments.paper.sections import extra_claims`, then
#    `extra_claims(chosen.records, "V-B", first=3)[0].verdict`.
# 2. **One run is not a scheme.** Predict, for the long memory, whether the best epsilon-greedy run scores above
#    the worst Boltzmann run, and how far apart the best and the worst Boltzmann runs lie compared with the gap
#    between the two schemes' means. Then check:
#    `from famula_lib.experiments.reading.statistics import run_scores`, then
#    `{n: (run_scores(r.scores).min(), run_scores(r.scores).max()) for n, r in long_memory.records.items()}`.
# 3. **Two runs per scheme.** Run this notebook with `profile="teach"` (minutes; or `make reproduce PROFILE=teach`
#    for every notebook, outputs in `build/executed/teach/`). Before you look, predict C7's verdict there (Boltzmann
#    minus epsilon-greedy; the paper: +20 points) and whether you would report it.
#
# <details><summary>Worked answers (open after predicting)</summary>
#
# 1. **Not reproduced, as over 10 episodes.** At the start both schemes explore almost uniformly (epsilon and T near
#    1: a random action, or a softmax of nearly equal values), so their fingertips wander alike over the whole area,
#    and 90 % of the visits need nearly the same share of the cells in both; in the chosen world the two stay alike
#    through the whole annealing phase (the C8 table above). The window was fixed before the runs because a verdict
#    can depend on it.
# 2. **Far apart, and the ranges overlap.** Each scheme's 25 runs spread over many times the gap between the two
#    means, so the best run of either scheme beats the worst run of the other: one run, or the best of a few, says
#    nothing about which scheme is better. Only the mean over the runs, with its interval, can (the claims table
#    above); that is also why the paper's "highest maximum score" (C5) is weak evidence.
# 3. **Whatever it reads, not evidence.** A bootstrap interval over 2 runs only spans the two values: it looks
#    narrow and means little, so C7's verdict there is not evidence either way; the chosen world's 25 runs above
#    are.
#
# </details>

# %%
from famula_lib.artifact.notebook import provenance

provenance(profile)
