"""Section V, the experiments, in rooms that import only downward (each room only the rooms before it, and learner/,
world/, checks; ``tests/test_import_graph.py`` checks it):

1. ``registry/``: what to train, where, and how much: worlds as data, settings, protocols and profiles, the
   learnability map's plan, the pre-registered protocols of issues "trust" and "robust" (worlds, settings,
   learnability_plan, trust_plan, multiverse_plan)
2. ``runs/``: training and recording: resumable runs, their records on disk, provenance, groups and sweeps, trained
   agents kept, notebook 03's results file, notebook 04's world checks (provenance, records, groups, sweep_tasks,
   sweep_merge, sweep_backends, sweep, agents, results_file, world_checks)
3. ``reading/``: how records are read: a run's score and the comparisons, the claims and their verdicts, the
   learnability rule, Table I's tables, plain-prose findings, figures (knows no run, only records handed to it)
   (statistics, verdicts, claims, learnability_rule, tables, relative, findings, world_figures, plots, map_records,
   trust_rules, multiverse_rules)
4. ``studies/``: what each study measures and trains: notebooks 02-03, the learnability map, the searches, the SB3
   baseline, trained agents played, the score's readings, Table I at the paper's scale (and its memory axis) and in
   the chosen world (model_study, q_network_study, reference_run, learnability, search, optuna_search, sb3_baseline,
   trained_agent, score_reading, paper_scale, memory_axis, chosen_world)
5. ``beyond/``: the paper's own next step, built on what the studies trained: setting the clock from the familiarised
   networks (familiarised, transfer)
6. ``paper/``: what the reader is shown: the sections of paper_results.md and of the notebooks, composed from the
   studies' records (summary, learnability_map, chosen_world_report, sections, paper_scale_report, answer,
   paper_results, trust_report, multiverse_report, transfer_report)
7. ``command/``: the command line (python -m famula_lib <command>), above everything it runs (cli)
"""
