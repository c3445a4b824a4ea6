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
# # 01 · Scenario (Section II): the table, the toy clock and the fingertip
#
# > *"In our simulated environment, the actuator is modeled after the tip of a finger of a robotic hand sliding over
# > the table in front of the robot. [...] we placed a complex object with rich physical dynamics in the center of the
# > simulated table. The object was modeled after a real toy clock."* (Section II)
#
# This notebook builds that world (`famula_lib/world/clock.py`, `famula_lib/world/env.py`), shows it, measures the physical
# properties the paper names (static friction, the law of the lever, inertia that keeps a pushed hand turning), and
# calibrates its difficulty with two reference policies **before any learning**.

# %% tags=["parameters"]
profile = "quick"  # smoke | quick | teach | full: how many calibration episodes (see famula_lib/experiments/registry/settings.py)
seed = 0  # first seed of the calibration episodes

# %%
from famula_lib.artifact.notebook import check_parameters

params = check_parameters(globals(), profile=str, seed=int)  # stops on an unknown or ill-typed parameter

# %%
import dataclasses
import time

import matplotlib.pyplot as plt
import numpy as np

from famula_lib.experiments.registry.settings import get_protocol
from famula_lib.experiments.reading.plots import figure_path
from famula_lib.experiments.reading.world_figures import (
    coast_figure,
    lever_figure,
    representative_world,
    save_rollout_gif,
    scene_figure,
    scores_figure,
)
from famula_lib.world.clock import ClockParams
from famula_lib.world.env import ClockTableEnv
from famula_lib.world.policies import RandomPolicy, ScriptedPolicy, evaluate_policy
from famula_lib.world.properties import coast_down_steps, coast_trace, impulse_threshold, push_force_threshold

protocol = get_protocol(profile)
P = ClockParams()
print(protocol)

# %% [markdown]
# ## The physical constants
#
# The paper gives none of them. We chose a plausible toy clock once, before any learning, and fixed them in one frozen
# dataclass, `ClockParams` (each field's comment in `clock.py` gives its meaning):
#
# * a **32 cm x 32 cm** operating area with the clock at its centre, bounded by thin walls backed by deep blocks, which
#   hold the fingertip at any speed: pymunk finds a contact only at the end of a 25 ms step, so a step that would carry
#   the fingertip's centre across a wall is split until the wall is met first (`ClockWorld._crossing_split`; only
#   above 0.68 m/s, which the fingertip reaches only in the map's 100 and 150 mN worlds of notebook 04);
# * a **12 cm** long hand and an **8 cm** short hand, 1.2 cm wide, 20 g and 15 g, each pinned at its inner end (the pin
#   never moves) and free to turn full circles; the hands pass over each other (one collision group);
# * each hand sits in a **friction clutch**: a break-away (static) torque of 0.8 x F x L, where F = 25 mN is the
#   fingertip's action force and L the hand's length, and a ~10x lower kinetic torque once it turns (a smooth bearing);
# * a **2.4 cm fingertip** of 50 g effective mass, sliding with linear drag (time constant 0.5 s, so the 0.5 m/s^2
#   of one action gives a top speed of about 0.25 m/s);
# * **one time-step = 0.1 s**, simulated in 4 pymunk steps of 25 ms. A pilot outside this project found one decision
#   per 1/60 s not learnable by the paper's DQN in 100 episodes and one per 0.1 s learnable; 1500 steps are then
#   2.5 minutes of play per episode.
# * a hand **moves** in a time-step when its mean angular speed over the step exceeds 0.1 rad/s (0.57 degrees per
#   step); this is the event both the score and the goal-derived reward count.

# %%
for f in dataclasses.fields(P):
    print(f"{f.name:28s} {getattr(P, f.name)}")

# %% [markdown]
# ## The scene (Fig. 2) and the actions (Section II-A)
#
# Fig. 2 of the paper draws 10 rays; Fig. 3 feeds the network 10 numbers, *two* frames of a **5**-ray scan. We take 5
# rays by default (`n_rays` is a parameter of the environment; 10 works too). Each ray reads the distance from the
# fingertip's *rim* to the first hand or boundary, so "having contact with an object would [...] correspond to at
# least one of the distance scans being zero". Below: a 10-ray scan as in Fig. 2, the distances it reads, and the 6
# actions. The scene is posed as in Fig. 2 (`representative_world` in `famula_lib/experiments/reading/world_figures.py`): the fingertip
# in open space beside the long hand's outer part, so that its rays meet a hand, the other hand and the boundary; an
# episode's own start (`env.reset(seed=...)`) may put it anywhere.

# %%
world = representative_world()
fig = scene_figure(world, n_rays=10)
fig.savefig(figure_path("fig2_scene.png", profile), dpi=120)
plt.show()
print("a 5-ray scan (m):", np.round(world.scan(5), 4))

# %% [markdown]
# ## Static friction and the law of the lever
#
# > *"Applying a force to the outer side of a clock hand makes it easier to induce movement than applying a force
# > somewhere in the middle of the clock hand due to static friction and the law of the lever."*
#
# Left: the smallest impulse that sets the long hand moving, against where it acts (a pinned rod answers an impulse J
# at distance d with an angular speed J d / I, so the threshold falls as 1/d). Right: the smallest *steady push* of
# the fingertip resting against the hand; the dashed line is the force of one action. The fingertip's own push starts
# the hand on its outer part only.

# %%
fractions = np.array([0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0])
impulses = [impulse_threshold(f) for f in fractions]
forces = [push_force_threshold(f) for f in fractions]
fig = lever_figure(fractions, impulses, forces, P.fingertip_force)
fig.savefig(figure_path("lever.png", profile), dpi=120)
plt.show()
moves_from = fractions[np.argmax(np.asarray(forces) <= P.fingertip_force)]
print(f"impulse threshold at the middle / at the end: {impulses[3] / impulses[-1]:.2f} (1/d predicts 2.00)")
print(f"the fingertip's push starts the long hand from {moves_from:.0%} of its length outwards")

# %% [markdown]
# ## Inertia against friction: a pushed hand keeps turning
#
# > *"reactions can also sustain for a longer time due to, e.g., the interplay between inertia and friction"*
#
# A hand set turning (as right after a push) decelerates under kinetic friction at tau_k / I and stops when static
# friction catches it. Every one of these coasting steps counts as *passive* movement in the score.

# %%
speeds = [0.5, 1.0, 1.5, 2.0, 2.5, 3.0]
steps = [coast_down_steps(w) for w in speeds]
traces = {w: coast_trace(w, 40) for w in (1.0, 2.0, 3.0)}
fig = coast_figure(speeds, steps, P.step_duration, traces)
fig.savefig(figure_path("coast_down.png", profile), dpi=120)
plt.show()
for w, s in zip(speeds, steps):
    print(f"pushed to {w:.1f} rad/s: keeps moving for {s} steps ({s * P.step_duration:.1f} s)")

# %% [markdown]
# ## Calibration: a random and a scripted policy
#
# Before any learning the world must be neither trivial nor impossible. A **uniformly random** policy is the floor; a
# **scripted** policy that reads the true state (which the robot never sees) goes behind the long hand's outer end and
# pushes it along its circle: roughly the ceiling. The paper's Table I ranges from 38 % (goal-derived reward alone,
# average) to 65 % (best run). Each policy plays `calibration_episodes` episodes of `steps_per_episode` steps, episode
# i with seed `seed + i`.

# %%
start = time.perf_counter()
n, T = protocol.calibration_episodes, protocol.steps_per_episode
random_scores = evaluate_policy(lambda s: RandomPolicy(s), n_episodes=n, seed=seed, steps=T)
scripted_scores = evaluate_policy(lambda s: ScriptedPolicy(), n_episodes=n, seed=seed, steps=T)
elapsed = time.perf_counter() - start
fig = scores_figure({"random": random_scores, "scripted": scripted_scores},
                    {"paper: goal-derived avg 38 %": 38.0, "paper: best 65 %": 65.0})
fig.savefig(figure_path("calibration.png", profile), dpi=120)
plt.show()
print(f"profile {profile}: {n} episodes x {T} steps per policy, {elapsed:.1f} s")
print(f"random policy:   {random_scores.mean():5.1f} +- {random_scores.std():4.1f} %")
print(f"scripted policy: {scripted_scores.mean():5.1f} +- {scripted_scores.std():4.1f} %")

# %% [markdown]
# The random policy keeps a hand moving only a few percent of the time: its actions mostly cancel, and a thin hand is
# hard to hit hard enough at its outer part by chance. The scripted policy keeps the long hand turning almost
# always. Learning has everything to gain between the two.
#
# ## A scripted rollout
#
# The animation below (saved as `figures/scripted_rollout.gif`) shows 15 s of the scripted policy with its 5-ray
# scan: watch the fingertip go round behind the long hand's outer end and push it along its circle.

# %%
from IPython.display import Image

gif = save_rollout_gif(ClockTableEnv(n_rays=5), ScriptedPolicy(), figure_path("scripted_rollout.gif", profile),
                       steps=150 if profile != "smoke" else 10, seed=seed)
print("saved", gif.relative_to(gif.parents[2]) if profile != "full" else gif.name)
Image(filename=str(gif))

# %% [markdown]
# ## What we found

# %%
from IPython.display import Markdown, display

from famula_lib.experiments.reading.findings import scenario_findings

display(Markdown(scenario_findings(impulses[3] / impulses[-1], moves_from, dict(zip(speeds, steps)), P.step_duration,
                                   random_scores, scripted_scores)))

# %% [markdown]
# ## Exercises: predict, then run
#
# Write your prediction down first, then add a cell here and run it (every function below is imported above; the
# constants are the fields of `ClockParams` printed above, and
# [docs/world.md](../docs/world.md) sums up what they give). Nothing here
# needs more than a few seconds.
#
# 1. **The lever.** Predict `impulse_threshold(0.25) / impulse_threshold(1.0)`: how much larger is the smallest impulse
#    that starts the long hand at a quarter of its length than at its outer end? Check: run it.
# 2. **A looser clutch.** Halve the long hand's break-away torque, `P_half = dataclasses.replace(P,
#    long_hand_static_friction=1.2e-3)`, and repeat the lever cell's `push_force_threshold(f, params=P_half)` for the
#    same `fractions`. Predict from which fraction of its length the fingertip's own push (`P.fingertip_force`, 25 mN)
#    now starts the hand (today: 60 %). Check: `fractions[np.argmax(np.asarray(forces) <= P.fingertip_force)]`.
# 3. **Less kinetic friction.** Predict `coast_down_steps(2.0, params=dataclasses.replace(P,
#    long_hand_kinetic_friction=0.125e-3))`, the coasting time of a hand pushed to 2 rad/s when its kinetic torque is
#    halved (today: 7 steps). Check: run it, and compare with `coast_down_steps(2.0)`.
#
# <details><summary>Worked answers (open after predicting)</summary>
#
# 1. **4.00** (3.99999). An impulse J at distance d from the pin gives the hand an angular speed J d / I, and the
#    hand starts when that speed reaches a fixed threshold, so the smallest J falls as 1/d: a quarter of the distance,
#    four times the impulse (the cell above printed 2.00 for the middle).
# 2. **From 30 % outwards.** The steady force that turns the hand scales with the clutch's break-away torque (at the
#    outer end 17.9 mN becomes 9.8 mN, at 30 % 38.9 mN becomes 21.5 mN, below the 25 mN of an action). Not exactly
#    half at every point: the contact's friction and the fingertip's own drag do not scale with the clutch.
# 3. **15 steps** (1.5 s), about twice 7. Kinetic friction decelerates the hand at a constant tau_k / I, so the time to
#    slow from 2 rad/s to the catching speed grows as 1 / tau_k. A world with a longer coast gives the score more
#    passive movement per push, which is why these constants were fixed before any learning.
#
# </details>

# %% [markdown]
# ## Provenance

# %%
from famula_lib.artifact.notebook import provenance

provenance(profile)
