"""sacfae — SAC with a focus autoencoder, trained in a batched forest simulator (TorchRL).

Design (one concern per file)::

    config.py      one typed, nested dataclass config; presets ``paper`` / ``quick`` / ``smoke``;
                   unknown keys and bad values rejected with the accepted ones
    factories.py   build env, encoder, actor, critic, decoder from a config and the env's specs
    loss.py        SACFAELoss: TorchRL's SACLoss for actor/critic/alpha with the encoder kept
                   outside it (critic + reconstruction train it, the actor reads a detached
                   latent), reconstruction loss with SAC-AE's latent L2 and decoder weight decay,
                   two soft-update rates (encoder 0.025, Q 0.005) every 2 updates
    replay.py      on-device replay of 25,600 transitions in a memory-conscious layout
    collect.py     batched collection from N envs into replay, per-episode statistics
    trainer.py     Algorithm 1: collect, then 200 updates per finished episode; logging,
                   periodic evaluation, atomic checkpoints and resume
    checkpoint.py  atomic save / load, ``load_policy(path)``
    metrics.py     SR, CR, timeout rate, SPL (paper eq. 4), speeds, confidence intervals
    policies.py    the policy interface; non-learned controllers (random, goal-seeking)
    evaluation.py  seeded evaluation of any policy over scenes (same episodes for every method)
    tables.py      Table 2 layout, the paper's Table 2 numbers beside ours
    report.py      evaluation files: per-episode CSV, markdown, JSON, trajectory PNGs, depth GIFs
    evaluation_cli.py  the ``sacfae-evaluate`` options (``sacfae.evaluation.main``)
    logging.py     CSV (always) and TensorBoard (optional) loggers with namespaced keys
    cli.py         ``sacfae-train`` / ``sacfae-evaluate`` console scripts

Training data flow::

    ForestNavEnv --collect.py--> replay.py --sample--> loss.py --Adam--> encoder/actor/critic
         ^                                                                   |
         +---------------------------- acting policy <-----------------------+
"""

__version__ = "0.1.0"
