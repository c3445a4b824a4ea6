"""The paper room of the experiments: what the reader is shown: the sections of paper_results.md and of the notebooks,
composed from the studies' records.

It imports only the rooms below it (registry, runs, reading, studies) and learner/, world/, checks. Importing the room
imports nothing: this file holds only its docstring.

Modules:

* :mod:`famula_lib.experiments.paper.summary`: the reproducibility summary: the headline, what reproduced, what did not
* :mod:`famula_lib.experiments.paper.learnability_map`: what notebook 04 shows of the map; its paper_results.md section
* :mod:`famula_lib.experiments.paper.chosen_world_report`: Table I in the chosen world, beside the first world's
* :mod:`famula_lib.experiments.paper.sections`: what notebooks 05-07 show of a section of Table I
* :mod:`famula_lib.experiments.paper.paper_scale_report`: the paper's scale, the memory axis, the peer, the choice told
* :mod:`famula_lib.experiments.paper.answer`: the answer first: one screen for paper_results.md, the README and notebook
  00
* :mod:`famula_lib.experiments.paper.paper_results`: paper_results.md, composed section by section in reading order
"""
