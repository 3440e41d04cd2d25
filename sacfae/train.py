"""One training run (paper Algorithm 1, Table 1), read top to bottom: config -> env -> modules ->
loss -> replay -> loop -> the closing comparison. ``sacfae-train`` and
``recipes/train_sac_fae.py`` parse their flags in ``sacfae.cli`` and call :func:`train`.

The run folder gets ``config.json``, ``progress.csv`` (+ ``tensorboard/``), ``checkpoint.pt``,
``best_policy.pt``, ``learning_curve.png`` and, with ``train.final_episodes``, the seeded closing
comparison in ``final_evaluation/`` and ``summary.json``; ``sacfae.checkpoint.load_policy(folder)``
rebuilds the kept policy.
"""

from __future__ import annotations

import json
import math
import os

from .builders import (build_agent, build_env, build_loss, build_optimizer, build_policy, build_replay,
                       build_target_updater, env_specs)
from .config import Config, resolve_device
from .run_folder import RunFolder
from .trainer import BEST_POLICY, EVAL_SEED_OFFSET, Trainer

__all__ = ["train", "final_comparison", "print_summary"]


def train(cfg: Config, run: RunFolder) -> dict:
    """Train ``cfg`` into the locked ``run`` folder (new or resumed); returns the summary."""
    import torch

    device = resolve_device(cfg)
    torch.manual_seed(cfg.seed)  # the one global seed; the envs own their generators
    if cfg.train.threads:
        torch.set_num_threads(cfg.train.threads)

    # env: N parallel forests for training, a separate batch for the periodic greedy evaluation
    env = build_env(cfg, device)
    eval_env = (build_env(cfg, device, num_envs=min(cfg.collect.num_envs, cfg.train.eval_episodes),
                          seed=cfg.seed + EVAL_SEED_OFFSET) if cfg.train.eval_episodes else None)

    # modules: encoder (+ decoder for FAE/RAE), actor, ONE critic, built from the env's specs
    agent = build_agent(cfg, env_specs(env, cfg.model.normalize_state), device)
    policy = build_policy(agent)  # depth -> latent -> detach -> actor

    # loss: SACLoss with the encoder outside it, reconstruction, two-rate target updates
    loss = build_loss(cfg, agent)
    updater = build_target_updater(cfg, loss)  # before the first loss call (TorchRL)
    optimizer = build_optimizer(cfg, loss)

    # replay: on-device, uint8 depth stacks
    replay = build_replay(cfg, device)

    # loop: collect -> updates per finished episode -> log / evaluate / checkpoint
    trainer = Trainer(cfg, run, env=env, eval_env=eval_env, agent=agent, loss=loss, optimizer=optimizer,
                      updater=updater, replay=replay, policy=policy)
    finished_before = run.resumed and trainer.counters["episodes"] >= cfg.train.episodes
    summary = trainer.run()
    summary["episodes_asked"] = cfg.train.episodes
    summary["episodes_per_round"] = cfg.collect.episodes_per_round

    # the kept policy beside the blind controller on fresh seeded episodes (not after a stop
    # signal: a scheduler's grace period is short; a resume runs it)
    earlier = _read_summary(run.path) if finished_before else {}
    if earlier and summary["eval"] is None:  # no round ran: the last validation stays the run's
        summary["eval"] = earlier.get("eval")
    if cfg.train.final_episodes and not summary["interrupted"] and not summary["stopped_by"]:
        if "final" in earlier:  # a resumed run that had finished: its comparison stands
            summary["final"], summary["final_reused"] = earlier["final"], True
        else:
            summary["final"] = final_comparison(cfg, run.path, device)
    with open(run.path / "summary.json.tmp", "w") as f:
        json.dump(_finite(summary), f, indent=2, default=str, allow_nan=False)
    os.replace(run.path / "summary.json.tmp", run.path / "summary.json")
    return summary


def _finite(value):
    """``value`` with every NaN or infinity as ``None``: ``summary.json`` is strict JSON (the best
    return of a run without evaluation is -inf in memory)."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite(v) for v in value]
    return value


def _read_summary(folder) -> dict:
    try:
        return json.loads((folder / "summary.json").read_text())
    except (OSError, ValueError):
        return {}


def final_comparison(cfg: Config, folder, device) -> dict:
    """The kept policy (``best_policy.pt``, else the last) and the blind goal-seeking controller
    on the same ``train.final_episodes`` seeded episodes of the run's scene (evaluation seed 0:
    forests never trained on), written to ``final_evaluation/<method>``."""
    from .checkpoint import load_policy
    from .evaluation import evaluate
    from .policies import GoalSeekingPolicy, PolicyFactory
    from .report import write_outputs
    from .tables import SCENES

    scene = cfg.env.forest.density
    if scene not in SCENES:
        return {"skipped": f"the run trains at density {scene!r}, not one of the scenes {', '.join(SCENES)}"}
    source = folder / BEST_POLICY if (folder / BEST_POLICY).exists() else folder
    methods = {"learned": load_policy(source, device=device),
               "blind": PolicyFactory("GoalSeeking (blind)", GoalSeekingPolicy.from_env)}
    out = {}
    for name, policy in methods.items():
        result = evaluate(policy, scenes=[scene], episodes=cfg.train.final_episodes, seed=0, device=device,
                          env_config=cfg.env, record_forests=6, record_videos=1,
                          name="SAC (kept policy)" if name == "learned" else None, progress=cfg.train.progress)
        # The run owns this folder: a resumed run's comparison replaces the earlier one.
        write_outputs(result, folder / "final_evaluation" / name, videos=1, plots=6, replace=True)
        m = result.metrics[scene]
        out[name] = {k: {"value": e.value, "low": e.low, "high": e.high} for k, e in m.as_dict().items()}
    return out


def print_summary(summary: dict) -> None:
    c = summary["counters"]
    print(f"finished {c['episodes']} episodes, {c['env_steps']} env steps, {c['updates']} updates in "
          f"{c['elapsed_s']:.0f} s -> {summary['folder']}")
    asked, per_round = summary.get("episodes_asked"), summary.get("episodes_per_round")
    if asked is not None and c["episodes"] > asked:
        print(f"  ({asked} asked: training stops after the round that reaches them, and a round counts every "
              f"episode that ended in it, at least {per_round}, so {c['episodes']} finished)")
    best, rows = summary.get("best_eval"), summary.get("revalidation")
    if best and best["success_rate"] >= 0:
        where = "" if rows else f" (policy in {summary['folder']}/{BEST_POLICY})"
        print(f"best periodic greedy evaluation: success {best['success_rate']:.2f}, return {best['return']:.1f}{where}")
    if rows:
        print("re-validated on fresh episodes (success rate: periodic evaluation, fresh, over all its episodes):")
        for r in rows:
            kept = f"  <- kept in {summary['folder']}/{BEST_POLICY}" if r["kept"] else ""
            print(f"  episode {r['episodes']:5d}: {r['evaluation_success_rate']:.2f}, "
                  f"{r['revalidation_success_rate']:.2f}, {r['success_rate']:.2f} over {r['episodes_flown']}{kept}")
    final = summary.get("final")
    if final and "skipped" not in final:
        print("closing comparison on the same seeded episodes (forests never trained on), SR [95% interval]:")
        for name, m in final.items():
            sr, cr, spl = m["SR"], m["CR"], m["SPL"]
            print(f"  {name:8s} SR {sr['value']:.2f} [{sr['low']:.2f}, {sr['high']:.2f}]  CR {cr['value']:.2f}  "
                  f"SPL {spl['value']:.2f}")
    elif final:
        print(f"closing comparison skipped: {final['skipped']}")
    if summary.get("final_reused"):
        print("(the run had finished before this resume: its closing comparison was kept, not flown again; "
              "raise --episodes to train on)")
    print(f"learning curve: {summary['learning_curve']}")
    if summary.get("interrupted") or summary.get("stopped_by"):
        why = summary.get("stopped_by") or "interrupted"
        print(f"{why}: checkpoint written at round {c['rounds']}; continue with --resume {summary['folder']}")
