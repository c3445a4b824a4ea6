"""Beyond the paper: setting the clock (issue "set the clock"), told from the records: the task's references, the
three arms' success curves in one figure, the pre-registered verdict "familiarisation speeds learning to set the
clock" (:mod:`famula_lib.experiments.beyond.transfer`), for notebook 09, ``paper_results.md`` and the answer screen."""

from __future__ import annotations

import io
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from famula_lib.experiments.beyond import transfer as tr
from famula_lib.experiments.beyond.clock_play import load_references, watch
from famula_lib.experiments.reading.statistics import compare
from famula_lib.experiments.reading.tables import markdown_table
from famula_lib.experiments.registry.settings import LONG_REPLAY

__all__ = ["TRANSFER_FIGURE", "TRANSFER_HEADING", "arms_figure", "play_gif", "transfer_answer", "transfer_cell",
           "transfer_markdown"]

TRANSFER_HEADING = "## Beyond the paper: setting the clock"
TRANSFER_FIGURE = "transfer_set_the_clock.png"


def _arms(level: str, out: Path | None) -> dict[str, dict[str, np.ndarray]]:
    return {arm: a for arm in tr.ARMS if (a := tr.load_arm(arm, level, out)) is not None}


def transfer_answer(level: str = "minute", out: Path | None = None) -> str | None:
    """One sentence: the verdict with its numbers, or ``None`` while the familiarised or scratch arm is missing."""
    arms = _arms(level, out)
    if "familiarised" not in arms or "scratch" not in arms:
        return None
    fam_auc, scratch_auc = (tr.area_under_curve(arms[a]) for a in ("familiarised", "scratch"))
    verdict, c = tr.transfer_verdict(fam_auc, scratch_auc)
    says = {"reproduced": "speeds learning to set the clock",
            "not reproduced": "does not speed learning to set the clock",
            "inconclusive": "neither shows nor rules out a speed-up in learning to set the clock"}[verdict]
    text = (f"Setting the clock (level {level!r}, beyond the paper): familiarisation {says} ({verdict}: the area "
            f"under the success curve, familiarised minus scratch, {c.text(3)}, {fam_auc.size} runs).")
    if "frozen" in arms:  # beside the verdict, not part of it: what learning on the task added to the familiarised
        learned = compare(fam_auc - tr.area_under_curve(arms["frozen"]))
        how = ("raised the familiarised networks above" if learned.ci_low > 0 else
               "left the familiarised networks below" if learned.ci_high < 0 else
               "did not lift the familiarised networks measurably above")
        text += (f" Learning on the task {how} themselves frozen (familiarised minus frozen "
                 f"{learned.text(3)}; frozen, they set it in {tr.success_rates(arms['frozen']).mean():.0%} of tries"
                 + (f", the random policy in {refs['references'][f'random/{level}']['success_rate']:.0%} of its "
                    f"episodes" if (refs := load_references(out)) is not None else "") + ").")
    return text


def transfer_cell(level: str = "minute", out: Path | None = None) -> str:
    """The answer table's cell: the area under the success curve, familiarised minus scratch, and the verdict (or
    ``pending``)."""
    arms = _arms(level, out)
    if "familiarised" not in arms or "scratch" not in arms:
        return "pending"
    verdict, c = tr.transfer_verdict(*(tr.area_under_curve(arms[a]) for a in ("familiarised", "scratch")))
    return f"area {c.text(3)} (`drive_50mN`, replay {LONG_REPLAY:,}): {verdict}"


def arms_figure(level: str = "minute", out: Path | None = None):
    """The three arms' success rate per block (mean over runs, one standard deviation shaded), the scripted
    controller's and the random policy's success rates as lines."""
    fig, ax = plt.subplots(figsize=(7.5, 3.8), layout="constrained")
    for k, (arm, arrays) in enumerate(_arms(level, out).items()):
        rates = tr.success_rates(arrays)
        mean, sd = rates.mean(axis=0), rates.std(axis=0)
        x = np.arange(1, rates.shape[1] + 1)
        ax.plot(x, mean, color=f"C{k}", label=f"{arm} ({rates.shape[0]} runs)")
        ax.fill_between(x, np.clip(mean - sd, 0, 1), np.clip(mean + sd, 0, 1), color=f"C{k}", alpha=0.15)
    refs = load_references(out)
    if refs is not None:
        for name, style in (("scripted", ":"), ("random", "--")):
            r = refs["references"][f"{name}/{level}"]
            ax.axhline(r["success_rate"], color="k", ls=style, lw=1, label=f"{name} policy (one try per episode)")
    ax.set(xlabel=f"block of {tr.BLOCK_STEPS} steps", ylabel="success rate (tries that set the clock)",
           ylim=(0, 1.02), title=f"Setting the clock, level {level!r}, in {tr.WORLD}")
    ax.legend(fontsize=8, loc="upper left")
    return fig


def transfer_markdown(out: Path | None = None, figure_links: bool = True) -> list[str]:
    """The section: the answer, the figure, the arms' readings and the references, what is pending."""
    lines = [f"{TRANSFER_HEADING} (issue \"set the clock\", pre-registered)", ""]
    answer = transfer_answer("minute", out)
    lines += [answer if answer else "Not answered yet: the transfer runs are pending "
              "(`python -m famula_lib.experiments.beyond.transfer run`).", ""]
    if figure_links and answer:
        lines += [f"![the three arms](figures/{TRANSFER_FIGURE})", ""]
    rows = []
    for level in tr.LEVELS:
        for arm, arrays in _arms(level, out).items():
            rates = tr.success_rates(arrays)
            steps = arrays["success_steps"].sum() / max(arrays["successes"].sum(), 1)
            rows.append([level, arm, f"{rates.shape[0]} x {rates.shape[1]}", f"{tr.area_under_curve(arrays).mean():.3f}",
                         f"{rates[:, -5:].mean():.2f}", f"{steps:.0f}" if arrays["successes"].sum() else "-"])
    if rows:
        lines += [markdown_table(["level", "arm", "runs x blocks", "area under the success curve",
                                  "success, last 5 blocks", "steps to set (mean)"], rows), ""]
    refs = load_references(out)
    if refs is not None:
        cells = [[key.replace("/", ", level "), f"{r['success_rate']:.0%}",
                  "-" if np.isnan(r["mean_steps"]) else f"{r['mean_steps']:.0f}"]
                 for key, r in refs["references"].items()]
        episodes = refs["references"]["scripted/minute"]["episodes"]
        lines += [(f"References in `{refs['world']}`, {episodes} episodes each (seeds {refs['seeds'][0]}-"
                   f"{refs['seeds'][1]}, at {refs['git_commit']}):"), "",
                  markdown_table(["policy", "set", "steps to set (mean)"], cells), ""]
    return lines


def play_gif(arm: str, level: str, target_time: str, learning: bool, steps: int = 600, seed: int = 0,
             out: Path | None = None) -> tuple[bytes | None, str]:
    """Notebook 09's play cell: the arm's best network sets the clock to ``target_time`` (learning off or on), as an
    animated GIF's bytes and a line saying what happened; ``(None, why)`` where the arm has not run yet."""
    try:
        frames, done = watch(arm, level, target_time, learning, steps, seed, out=out)
    except FileNotFoundError as missing:
        return None, f"Nothing to watch yet: {missing}"
    buffer = io.BytesIO()
    frames[0].save(buffer, format="GIF", save_all=True, append_images=frames[1:], duration=100, loop=0)
    what = (f"set in {done['steps']} steps" if done["set"] else
            f"not set in {done['steps']} steps (off by {', '.join(f'{e:.0f}' for e in done['errors_deg'])} degrees)")
    return buffer.getvalue(), (f"The {arm} arm's best network, greedy, learning {'on' if learning else 'off'}, "
                               f"target {target_time}: {what}.")
