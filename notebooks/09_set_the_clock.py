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
# # 09 · Beyond the paper: setting the clock
#
# The paper ends on its own next step: "An interesting follow-up experiment would be to attempt to develop higher
# level goal-directed action concepts, such setting the clock to a specific time, based on the fundamental object
# manipulation capabilities acquired through this approach" (Section VII). This notebook builds that task and asks
# the paper's question of it: **does familiarisation help?** The answer first (generated from the committed records;
# "pending" where they are still running):

# %% tags=["parameters"]
profile = "quick"  # smoke | quick | teach | full: how many episodes the reference policies play here
level = "minute"  # minute | both: which hands must be set
target_time = "4:30"  # the time the play cell asks for (H:MM, minutes on the 5-minute grid)
learning = False  # whether the watched network keeps learning while it sets the clock

# %%
from famula_lib.artifact.notebook import check_parameters

params = check_parameters(globals(), profile=str, level=str, target_time=str, learning=bool)

# %%
from IPython.display import Image, Markdown, display

from famula_lib.experiments.beyond import transfer
from famula_lib.experiments.paper.transfer_report import arms_figure, play_gif, transfer_answer, transfer_markdown

display(Markdown(transfer_answer(level) or "**Pending**: the transfer runs have not been recorded yet "
                 "(`python -m famula_lib.experiments.beyond.transfer run`)."))

# %% [markdown]
# ## The task
#
# `famula/SetTheClock-v0` (`famula_lib/world/set_the_clock.py`) is the clock table of notebook 01 unchanged (the
# fingertip, its six actions, the two hands in their friction clutches, the walls) with a target time drawn at each
# reset on a 5-minute grid. A real clock: 12 at the top of the table, the hands turning clockwise; at h:m the minute
# hand (the long one) points at 6 m degrees and the hour hand at 30 h + m / 2 degrees.
#
# - **What the robot observes**: the paper's two 5-ray scans, and then what a robot looking at the clock and told the
#   target would know: sin and cos of (target - current) for each hand. We chose the differences because they are
#   what a policy needs (which way and how far to turn each hand), they do not change when the whole problem is
#   rotated, and they are the same 4 numbers at both levels. `observe="absolute"` gives the 8 raw angles' sines and
#   cosines instead.
# - **Reward**: progress toward the target (10 per radian that a counted hand's distance to its target shrinks), a
#   bonus of 10 when the counted hands have rested within tolerance (7.5 degrees for the minute hand, 15 for the hour
#   hand) for 5 steps, which ends the episode, and the base task's penalties for pushing the wall and for stalling.
#   Every magnitude is a field of `SetTheClockParams`.
# - **Levels**: the minute hand alone, then both hands.
#
# Here is a start, with the target written above it:

# %%
import gymnasium as gym
import matplotlib.pyplot as plt

import famula_lib

from famula_lib.experiments.registry.worlds import get_world

env = gym.make(famula_lib.SET_THE_CLOCK_ID, level=level, render_mode="rgb_array", params=get_world(transfer.WORLD).params)
obs, info = env.reset(seed=0, options={"target_time": target_time})
fig, ax = plt.subplots(figsize=(3.6, 3.6))
ax.imshow(env.render())
ax.set_axis_off()
ax.set_title(f"set {target_time}: off by " + ", ".join(f"{e:.0f}" for e in info["hand_errors_deg"]) + " degrees")
print("observation:", obs.shape, "(10 scan distances in m, then sin/cos of each hand's difference to its target)")

# %% [markdown]
# ## The references
#
# A scripted controller that reads the true state (the upper reference) and the random policy (the lower one), in
# the world of Table I at the long memory (`drive_50mN`). The committed numbers (40 episodes per level) are in the
# table at the end; here each plays a few episodes afresh.

# %%
from famula_lib.experiments.beyond.clock_play import reference_results

episodes = {"smoke": 2, "quick": 5}.get(profile, 20)
for name, result in reference_results(level, episodes).items():
    print(f"{name:10s} {result.summary()}")

# %% [markdown]
# ## The experiment, pre-registered
#
# Three arms, one run per kept network of Table I's best configuration at replay 100,000 (its runs 8-24, retrained
# bit for bit and kept, `famula_lib/experiments/beyond/familiarised.py`), the same learner and seeds in every arm:
#
# - **familiarised**: the kept network, its input widened by the 4 new inputs with weights of zero, so that at the
#   first step it acts exactly as the network that familiarised itself with the clock; then trained on the task;
# - **scratch**: the same network freshly initialised, trained the same way;
# - **frozen**: the familiarised network with learning off: what it knows without learning.
#
# The trainer runs blocks of 1500 steps; a try that sets the clock ends and the next begins at once. Per block the
# success rate is the share of tries that set the clock; the area under that curve (its mean over the blocks) is
# each run's number. The rule, committed before the runs: familiarised minus scratch, paired by run, with a 95 %
# bootstrap interval: reproduced above 0, not reproduced below 0 or within +-0.05, else inconclusive.

# %%
fig = arms_figure(level)
display(Markdown("\n".join(transfer_markdown(figure_links=False))))

# %% [markdown]
# ## Watch it
#
# Choose a time (the parameter `target_time`) and whether the network keeps learning (`learning`): the familiarised
# arm's best network, acting greedily, sets the clock from the same start as above.

# %%
gif, told = play_gif("familiarised", level, target_time, learning, steps={"smoke": 60}.get(profile, 600))
print(told)
if gif is not None:
    display(Image(data=gif, format="gif"))

# %% [markdown]
# ## Exercises (predict, then run)
#
# 1. At the first step the familiarised arm acts exactly as the network of Table I. What does that network do with
#    the 4 new inputs, and what would you expect the frozen arm's success rate to be, against the random policy's?
# 2. Set `learning = True` and watch again. Within one try of a few hundred steps, can learning change what the
#    network does? (How many updates does it make before its replay holds a single success?)
# 3. The scripted controller sets the clock in under 150 steps. What does it know that the learner's observation
#    does not give it?
#
# ## What we found
#
# The first cell says it, from the records: the verdict of the pre-registered rule and the three arms' numbers.
