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
# # 04 · The learnability map: in which world can the paper's learner learn?
#
# **What this notebook finds** (the numbers are computed in "What we found" at the end): the paper gives none of the
# world's physical constants, and one of them, how fast the fingertip explores (its *drive*), decides whether the
# paper's learner learns at all. In the world fixed before any learning (`plausible`) nothing learns. Along the drive
# the learner learns, and a rule written down before Table I ran there chose `drive_50mN`. With a replay of 100,000
# instead of the paper's 1500 the same learner comes much closer to the paper's levels (Table I, notebook 08).
#
# The map first, then how it was made and the rule, then what the score measures.

# %% tags=["parameters"]
profile = "quick"  # smoke | quick | teach | full: only how many episodes the reference policies play per world here
seed = 100  # the reference policies' first seed (the map's seed)

# %%
from famula_lib.artifact.notebook import check_parameters

params = check_parameters(globals(), profile=str, seed=int)

# %%
import json

import matplotlib.pyplot as plt
from IPython.display import Markdown, display

from famula_lib.experiments.runs.records import RESULTS_DIR
from famula_lib.experiments.registry.settings import get_protocol
from famula_lib.experiments.reading.learnability_rule import NoLearnableWorld, choose_world
from famula_lib.experiments.reading.map_records import map_points
from famula_lib.experiments.paper.learnability_map import (
    choice_lines,
    map_figure,
    map_findings,
    map_rows,
    map_table,
)
from famula_lib.experiments.runs.world_checks import save_checks, world_checks
from famula_lib.experiments.reading.plots import figure_path
from famula_lib.experiments.registry.worlds import DRIVE_FORCES_MN, drive_world_name

protocol = get_protocol(profile)
worlds = [drive_world_name(f) for f in DRIVE_FORCES_MN]

# %% [markdown]
# ## Section II holds at every point
#
# The lever: the smallest impulse that starts the long hand at its middle, over the one at its outer end (notebook
# 01 measures 2.0 in `plausible`: the 1/d law). Coasting: time-steps the long hand keeps moving after being set turning
# at 3 rad/s. Both are properties of the clock, which the family leaves unchanged. The random and scripted policies
# show what the drive does to the task's difficulty (the scripted controller was tuned at 25 mN).

# %%
episodes = {"smoke": 1, "quick": 2}.get(profile, protocol.calibration_episodes)
steps = 300 if profile == "smoke" else 1500
checks = {w: world_checks(w, episodes=episodes, seed=seed, steps=steps) for w in worlds}
display(Markdown("| world | drive (mN) | top speed (m/s) | lever: middle / end | coast at 3 rad/s (steps) | random | "
                 "scripted |\n|---|---|---|---|---|---|---|\n" + "\n".join(
                     f"| {c.world} | {c.force_mn:g} | {c.top_speed:.2f} | {c.lever_ratio:.2f} | {c.coast_steps} | "
                     f"{c.random:.1f} | {c.scripted:.1f} |" for c in checks.values())))
print(f"reference policies: {episodes} episode(s) of {steps} steps per world, seeds {seed}..{seed + episodes - 1}")
assert all(c.lever_holds and c.coasts for c in checks.values())
if profile == "full":  # for paper_results.md's map (notebook 08, which runs after this one, reads them)
    save_checks(checks, episodes, seed, steps)

# %% [markdown]
# ## The map
#
# Every learner record of the map (train reading / greedy reading, each the mean over runs of each run's mean over
# its last 10 episodes, with 95 % bootstrap intervals). The random column is the random policy's mean score over the
# map's 4 runs x 40 episodes.

# %%
rows = map_rows()
display(Markdown(map_table(rows, checks)))
display(Markdown("**What the map shows.** " + map_findings(rows)))

# %%
fig = map_figure(rows)
fig.savefig(figure_path("learnability_map.png", profile), dpi=120)
plt.show()

# %% [markdown]
# ## How the map was made
#
# The paper gives none of the world's physical constants. The world fixed before any learning (`plausible`, notebook
# 01) turned out to be one where **no** setting of Table I learns (the first world's Table I in `paper_results.md`:
# every learner ends at 0.3-3.6 % against the random policy's 3.3 %), so the first Table I compares noise at the floor. Two choices that are not the
# paper's decide that: how fast the fingertip explores relative to the clock (its *drive*, a force per action the
# paper never gives) and how often the learner updates. This notebook maps the paper's learner along the drive and
# chooses one world by a rule written down **before** Table I runs there.
#
# **The family** (`famula_lib/experiments/registry/worlds.py`): the fingertip's force per action at 25, 37.5, 50, 75, 100 and
# 150 mN; its top speed F tau / m follows from the drag. Everything else is `plausible`'s, *including the clock's
# clutch torques*: it is the same toy clock whatever pushes it, so the law of the lever and the coasting of a pushed
# hand hold at every point (measured below). **The walls hold the fingertip at every point.** pymunk finds a wall
# contact only at the end of a 25 ms physics step, and above (r_f + r_w) / dt = 0.68 m/s the fingertip's centre
# could cross a wall's centre line within one step and be held outside by the block behind it (before the
# containment, 2 and 14 of 60 straight drives into a wall escaped at 100 and 150 mN). Only at those two points can
# the fingertip arrive that fast (`ClockParams.can_cross_walls`); there, a physics step that would carry its centre
# across a wall is split into parts short enough that the wall is met first (`ClockWorld._crossing_split`), and the
# fingertip bounces as off any wall. Every slower point, the chosen 50 mN included, keeps its trajectories bit for
# bit; the 100 and 150 mN records below were made with the containment (`tests/test_walls.py` drives into walls and
# corners for 1500 steps at 0.3 and 0.5 N).
#
# **The map's learner** is the paper's literal one: replay of the last 1500 steps, batches of 32, the Fig. 3 network,
# Boltzmann exploration annealed over 10 episodes, L1, and one update per environment step (DQN's usual reading; the
# paper gives no other). Beside it: one update every 4 steps (the first Table I's learner) at two points, and a
# replay of 100,000 (the paper's most doubtful stated value is one episode's worth) at three. All on the map's own
# seed, 100, disjoint from Table I's seed 0.
#
# **Successive halving** (the compute budget): stage 1, 4 runs x 40 episodes everywhere; stage 2, 8 runs x 100
# episodes for the paper's best configuration at every eligible point whose stage-1 curve still rises (episodes 31-40 above
# episodes 11-20 by more than one point). All five eligible points rose, and 5 x 8 runs x 100 episodes did not fit
# the first session's compute; so, decided after stage 1 and before any stage-2 or Table-I record, stage 2 ran first
# at the top 2 of them by their stage-1 number (eta = 3, `registry/learnability_plan.STAGE2_KEEP`), then at the others; **until
# all had run, the choice was provisional** (the cell below says which points are pending, if any; in the committed
# records none is, and the choice is final). A pending point could have changed the choice only by climbing from its
# stage-1 number to nearer 59 % than the chosen point. Goal-derived reward alone on stage 2 ran at the same points
# after the choice (`python -m famula_lib.experiments.studies.learnability goal-long`): the rule does not use it; it shows
# what all three rewards add to the goal-derived one in each world (the paper: 59 - 38 = +21 points).
#
# **The rule** (`famula_lib.experiments.studies.learnability.choose_world`, unit-tested on synthetic maps; committed before
# the map ran): a point's number is the paper's best configuration's average in the train reading (the mean over runs of each
# run's mean score over its last 10 episodes), from stage 2 where it ran, else stage 1. A point takes part if its
# random policy scores below 20 % (so the paper's goal-only 38 % is not trivial) **and** its best setting scores above
# twice its random policy (so the learner learns there); among those, the chosen world is the one closest to the
# paper's 59 %, and a point nearer 59 % that fails either condition is passed over. It calibrates one number of the
# paper; every other number of Table I there is a prediction. If no point passes both, the rule refuses and the
# replay size becomes the next axis.


# %% [markdown]
# ## The rule, applied

# %%
# NBVAL_CHECK_OUTPUT
try:
    stored = json.loads((RESULTS_DIR / "learnability" / "choice.json").read_text())
except FileNotFoundError:
    stored = None
    print("the map is not complete in this checkout: results/learnability/choice.json is missing")
if stored is not None:
    points = map_points()
    print("recomputed now from the records, with the paper's replay of 1500:")
    for p in points:
        print(f"  {p.world:14s} random {p.random:5.1f} %   best setting {p.best:5.1f} % (stage {p.stage}) "
              f"= {p.best / p.random:.1f}x random")
    try:
        print(f"  -> the rule picks, on these records: {choose_world(points)}")
    except NoLearnableWorld as error:
        print(f"  -> the rule refuses: {error}")
    display(Markdown("\n".join(choice_lines(stored))))

# %% [markdown]
# ## The next axis: the replay size
#
# Where the rule refuses with the paper's replay of 1500, the same rule runs along the same family with a replay of
# 100,000 transitions, a named deviation from the paper (one episode's worth of memory is the paper's most doubtful
# stated value). Its stage-1 numbers are the "best, replay 100k" column of the table above.

# %% [markdown]
# ## What the score measures
#
# Everywhere on the map the greedy reading lies far below the training reading, although Boltzmann at T = 0.01 is
# nearly greedy. With a replay of only the last 1500 steps the network keeps learning inside every episode, so the
# training score may measure the learning process rather than a policy the network holds. To tell which, each run's
# network after its last training episode of Table I in the chosen world plays one more episode from the same start
# in four modes (`famula_lib/experiments/studies/score_reading.py`): (a) as in training, (b) greedy with learning on,
# (c) greedy with learning off, (d) at T_end with learning off.

# %%
from famula_lib.experiments.studies.learnability import chosen_world
from famula_lib.experiments.studies.score_reading import first_reading, reading_figure, reading_summary

world = chosen_world() or "drive_50mN"
reading = first_reading(world)
if reading is None:
    print(f"no score reading in {world} yet: `python -m famula_lib.experiments.studies.score_reading --world {world}`")
else:
    display(Markdown(reading_summary(reading) + f" (code {reading['git_commit']}, {reading['seconds']:.0f} s, "
                     f"update {reading['update']})"))
    fig = reading_figure(reading)
    fig.savefig(figure_path("score_reading.png", profile), dpi=120)
    plt.show()

# %% [markdown]
# ## Exercises (predict, then run)
#
# 1. **The ceiling.** The rule admits only worlds whose random policy scores below 20 %. *Predict* which world the
#    next axis (replay 100,000) would choose with a ceiling of 13 %, then check in a new cell:
#    `choose_world(map_points(variant="replay100k"), ceiling=13.0)`.
# 2. **The update rate.** The map shows the paper's best configuration with one update every 4 steps (variant `tf4`) at 50 and
#    75 mN beside the paper's one update per step. *Predict* whether the slower learner scores above or below the
#    random policy there, then read the table's "1 update / 4 steps" column (or train it yourself on a short profile:
#    `python -m famula_lib train --world drive_75mN --setting goal_tutoring_penalty --variant tf4 --profile smoke`).
# 3. **What the score measures.** *Predict* the ratio of the greedy reading to the train reading at 100 mN, then
#    compute it from `rows` (`r["best"]["greedy"] / r["best"]["train"]`). Why can a network whose training episodes
#    move a hand 40 % of the time move it less often than chance when it plays greedily?
#
# <details><summary>Answers</summary>
#
# 1. `drive_50mN`. `drive_75mN`'s random policy (13.7 %) is then above the ceiling, so the rule takes the eligible
#    point closest to 59 % among the slower drives, which on the committed map is 50 mN. A choice this close to a ceiling is fragile, which is why the notebook prints the
#    random policy's score beside every point.
# 2. Below it at both points: with one update every 4 steps the annealed policy collapses (the first Table I's
#    learner did the same in `plausible`). Compare the table's "1 update / 4 steps" column with its "random" column.
# 3. About 0.2. With a replay of only the last 1500 steps, one episode's worth, the network is refitted to the states
#    the current episode visits. The greedy episode, played after training with learning off, keeps none of that
#    adaptation, and a deterministic policy that stalls at a wall scores less than random motion does.
#
# </details>

# %% [markdown]
# ## What we found
#
# Computed from the committed records, in three bullets; the choice and the memory axis in full are folded below
# them (and are sections of `paper_results.md`).

# %%
from famula_lib.artifact.notebook import folded
from famula_lib.experiments.paper.learnability_map import map_bullets
from famula_lib.experiments.paper.paper_scale_report import choice_markdown, memory_markdown

display(Markdown(map_bullets(rows)))
display(Markdown(folded("The choice, how sure the records make it, and the memory axis, in full",
                        "\n".join(choice_markdown()[2:] + memory_markdown(figure_links=False)[2:]))))

# %%
from famula_lib.artifact.notebook import provenance

provenance(profile)
