"""Train SAC_FAE (paper Algorithm 1, Table 1) in the batched forest simulator.

    python recipes/train_sac_fae.py                       # 'quick' preset: minutes, on CPU or GPU
    python recipes/train_sac_fae.py --preset paper --device cuda --encoder fae --density medium
    python recipes/train_sac_fae.py --output runs/a --resume          # continue after a crash

Reads top to bottom: config -> env -> modules -> loss -> replay -> loop. Every piece comes from
``sacfae.factories``; the loop is ``sacfae.trainer.Trainer``. The run folder gets
``config.json``, ``progress.csv`` (+ ``tensorboard/``), ``checkpoint.pt`` and
``learning_curve.png``; ``sacfae.checkpoint.load_policy(folder)`` rebuilds the policy.
"""

from __future__ import annotations

import os

# Before torch loads OpenMP: spinning idle OpenMP threads slow CPU updates ~15x on a shared,
# oversubscribed machine (measured); passive waiting costs nothing when the cores are free.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

import torch  # noqa: E402

from sacfae.cli import parse_train_args
from sacfae.config import resolve_device
from sacfae.factories import (env_specs, make_agent, make_env, make_loss, make_optimizer,
                              make_policy, make_replay, make_target_updater)
from sacfae.trainer import Trainer, print_summary


def main(argv=None) -> dict:
    # config: preset + flags, validated; saved beside the run
    cfg, folder, resume = parse_train_args(argv)
    device = resolve_device(cfg)
    torch.manual_seed(cfg.seed)  # the one global seed; the envs own their generators
    if cfg.train.threads:
        torch.set_num_threads(cfg.train.threads)
    print(f"training preset={cfg.preset} encoder={cfg.model.encoder} density={cfg.env.density} "
          f"envs={cfg.env.num_envs} episodes={cfg.train.episodes} on {device} -> {folder}")

    # env: N parallel forests for training, a separate one for greedy evaluation
    env = make_env(cfg, device)
    eval_env = (make_env(cfg, device, num_envs=min(cfg.env.num_envs, cfg.train.eval_episodes),
                         seed=cfg.seed + 10_000) if cfg.train.eval_episodes else None)

    # modules: encoder (+ decoder for FAE/RAE), actor, ONE critic, built from the env's specs
    agent = make_agent(cfg, env_specs(env, cfg.model.normalize_state), device)
    policy = make_policy(agent)  # depth -> latent -> detach -> actor

    # loss: SACLoss with the encoder outside it, reconstruction, two-rate target updates
    loss = make_loss(cfg, agent)
    updater = make_target_updater(cfg, loss)  # before the first loss call (TorchRL)
    optimizer = make_optimizer(cfg, loss)

    # replay: on-device, uint8 depth stacks
    replay = make_replay(cfg, device)

    # loop: collect -> 200 updates per finished episode -> log / evaluate / checkpoint
    trainer = Trainer(cfg, folder, env=env, eval_env=eval_env, agent=agent, loss=loss,
                      optimizer=optimizer, updater=updater, replay=replay, policy=policy,
                      resume=resume)
    summary = trainer.run()
    print_summary(summary)
    return summary


if __name__ == "__main__":
    main()
