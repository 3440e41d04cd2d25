"""sacfae — SAC with a focus autoencoder, trained in a batched forest simulator (TorchRL).

The data path reads one way: scene -> camera -> env (``sacfae.envs``) -> collector -> replay ->
loss -> trainer -> checkpoint -> evaluation, with the networks in ``sacfae.modules``. One file per
concern. ``sacfae.envs`` and ``sacfae.modules`` are libraries: they import nothing from the
modules listed here, which import them; and no module of the package imports itself back through
a chain of imports. ``tests/test_layering.py`` checks both on the source, lazy imports included
(docs/DESIGN.md §1)::

    config.py      the ONE typed config tree (the env's NavConfig is its ``env`` section),
                   presets laptop / laptop-card / paper / quick / smoke; one parser for presets,
                   flags, JSON
    builders.py    env, agent (encoder, decoder, actor, critic), loss, optimizer, replay and the
                   acting policy from a config and the env's specs
    collect.py     batched collection from N envs into the replay (Algorithm 1's inner loop)
    collect_ray.py the same rounds with the envs in Ray workers (``collect.backend=ray``)
    replay.py      on-device replay of 25,600 transitions in a memory-conscious layout
    loss.py        SACFAELoss: TorchRL's SACLoss with the encoder kept outside it (critic and
                   reconstruction train it, the actor reads a detached latent), two soft-update
                   rates (encoder 0.025, Q 0.005) every 2 updates; the optimizer
    run_folder.py  a run folder's rules: never overwritten, locked while written, resume needs a
                   checkpoint
    run_log.py     CSV (always) and TensorBoard (optional) logs with namespaced keys, the curve
    checkpoint.py  atomic save / load, ``load_policy(path)`` -> EvalPolicy
    trainer.py     the loop: schedule -> collect -> update -> log -> evaluate -> checkpoint
    train.py       one run, top to bottom, and its closing comparison with the blind controller
    rollout.py     THE rollout: fly a seeded wave of greedy episodes (evaluation, the trainer's
                   periodic check, recipes/fly.py)
    policies.py    the policy interface; non-learned controllers (random, goal-seeking)
    metrics.py     SR, CR, timeout rate, SPL (paper eq. 4), speeds, confidence intervals
    results.py     plain data: Episode (the one result of a flown episode), EvaluationResult
    tables.py      Table 2 layout, the paper's numbers beside ours
    evaluation.py  seeded evaluation of any policy over scenes (same episodes for every method)
    report.py      evaluation files: per-episode CSV, markdown, JSON, trajectory PNGs, depth GIFs
    plotting.py    the one picture convention (depth colours in metres, outcome colours)
    table2.py      the Table 2 reproduction pipeline; table2_stages.py its stages (resume,
                   provenance), table2_ray.py its Ray grid, table2_stats.py the seed-and-episode
                   bootstrap and verdicts, table2_export.py the result files
    settings_compare.py  two training settings (presets, overrides) on the same seeds and
                   episodes: the paired SR difference and each training's cost
    quiet.py       how loud the libraries are (TorchRL, Warp, Ray's init options)
    planners/      the EGO-Planner-style map-based baseline (occupancy, search, B-spline optimisation)
    cli.py         the command lines ``sacfae-train`` and ``sacfae-evaluate``

Training data flow::

    ForestNavEnv --collect.py--> replay.py --sample--> loss.py --Adam--> encoder/actor/critic
         ^                                                                   |
         +---------------------------- acting policy <-----------------------+
"""

__version__ = "0.2.0"
