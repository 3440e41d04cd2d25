"""Algorithm 1 of the paper: collect from N envs, then 200 gradient updates per finished episode;
logging, periodic greedy evaluation, atomic checkpoints and exact resume.

One *round* = :meth:`BatchCollector.collect` until ``collect.episodes_per_round`` episodes have
finished, then ``optim.updates_per_episode × finished`` updates (capped by
``optim.max_updates_per_round``; none before the replay holds ``optim.min_replay``). Networks act
in ``eval()`` mode (BatchNorm running statistics) and train in ``train()`` mode.

Hot path: loss terms are accumulated on the device; values reach the host once per log row.
A checkpoint is written only right after a log row, so ``resume`` truncates the CSV to the
checkpoint's round and continues with no lost or duplicated rows. The policy of the best greedy
evaluation is also kept (``best_policy.pt``; SAC's last policy is not always its best). A Ctrl-C
(SIGINT) lets the current round finish, then logs a row, writes a checkpoint and returns (the
summary says ``interrupted``), so ``--resume`` loses nothing; a second Ctrl-C stops at once, and
then at most the rounds since the last checkpoint are lost. The replay is not checkpointed (the
paper's 25,600 transitions are ~3.9 GB): a resumed run refills it before updating again.
"""

from __future__ import annotations

import contextlib
import signal
import threading
import time
from pathlib import Path

import torch
from tqdm.auto import tqdm

from .checkpoint import load_checkpoint, save_checkpoint
from .collect import BatchCollector, greedy_rollout, summarize
from .config import Config, config_to_dict, save_config
from .loss import LOSS_KEYS, total_loss
from .logging import RunLogger, plot_learning_curve

BEST_POLICY = "best_policy.pt"
TRAIN_KEYS = ("episodes", "env_steps", "updates", "success_rate", "crash_rate", "timeout_rate",
              "return", "length", "mean_speed", "replay_size", "obstacle_fraction")
EVAL_KEYS = ("success_rate", "crash_rate", "timeout_rate", "return", "length", "spl",
             "mean_speed")
LOSS_LOG = (*LOSS_KEYS, "alpha", "entropy", "td_error", "reconstruction_mse")
REWARD_TERMS = ("progress", "time", "blind", "goal", "crash")
TIME_KEYS = ("collect_s", "update_s", "updates_per_s", "env_steps_per_s", "elapsed_s")


def make_update_step(loss, optimizer, *, compile: bool = False, cudagraphs: bool = False,
                     autocast: str = "none"):
    """``step(batch) -> detached loss TensorDict``: forward, one backward of the summed terms,
    one optimizer step. The target update stays outside (its every-2 schedule is host control
    flow, which a CUDA graph cannot hold).

    ``compile``: ``torch.compile`` of the loss computation only (backward and step break graphs).
    ``cudagraphs``: the whole step as one CUDA graph (tensordict's ``CudaGraphModule``; needs a
    CUDA device and an optimizer built with ``capturable=True``). ``autocast="bf16"``: bf16
    autocast around the loss computation.
    """
    compute = torch.compile(loss) if compile else loss
    device_type = next(loss.parameters()).device.type
    if autocast not in ("none", "bf16"):
        raise ValueError(f"autocast={autocast!r} is not accepted; accepted: none, bf16")

    def step(batch):
        ctx = (torch.autocast(device_type, dtype=torch.bfloat16) if autocast == "bf16"
               else contextlib.nullcontext())
        with ctx:
            losses = compute(batch)
        total_loss(losses).backward()
        optimizer.step()
        optimizer.zero_grad(set_to_none=True)
        return losses.detach()

    if cudagraphs:
        if device_type != "cuda":
            raise ValueError("cudagraphs=True needs the networks on a CUDA device")
        from tensordict.nn import CudaGraphModule

        return CudaGraphModule(step, warmup=5)
    return step


def log_keys() -> list[str]:
    return ([f"train/{k}" for k in TRAIN_KEYS] + [f"eval/{k}" for k in EVAL_KEYS]
            + [f"loss/{k}" for k in LOSS_LOG] + [f"reward/{k}" for k in REWARD_TERMS]
            + [f"time/{k}" for k in TIME_KEYS])


class Trainer:
    """Runs Algorithm 1 for ``cfg.train.episodes`` finished episodes into ``folder``."""

    def __init__(self, cfg: Config, folder, *, env, eval_env, agent, loss, optimizer, updater,
                 replay, policy, resume: bool = False):
        self.cfg, self.folder = cfg, Path(folder)
        self.env, self.eval_env, self.agent = env, eval_env, agent
        self.loss, self.optimizer, self.updater = loss, optimizer, updater
        self.replay, self.policy = replay, policy
        self.collector = BatchCollector(env, policy, replay, cfg.optim.init_random_steps)
        self.counters = {"rounds": 0, "episodes": 0, "env_steps": 0, "updates": 0,
                         "elapsed_s": 0.0}
        self.update_step = make_update_step(loss, optimizer, compile=cfg.train.compile,
                                            cudagraphs=cfg.train.cudagraphs,
                                            autocast=cfg.train.autocast)
        self.best_eval = (-1.0, -float("inf"))  # (success rate, return) of the best evaluation
        self.folder.mkdir(parents=True, exist_ok=True)
        resumed = resume and (self.folder / "checkpoint.pt").exists()
        self.logger = RunLogger(self.folder, log_keys(), cfg.train.tensorboard, resume=resumed)
        if resumed:
            self._restore()
        self._last_updates = self.counters["updates"]
        save_config(cfg, self.folder / "config.json")

    # ------------------------------------------------------------------ state
    def state(self) -> dict:
        return {
            "config": config_to_dict(self.cfg),
            "specs": self.agent.specs.to_dict(),
            "policy": {"encoder": self.agent.encoder.state_dict(),
                       "actor": self.agent.actor.state_dict()},
            "loss": self.loss.state_dict(),
            "optimizer": self.optimizer.state_dict(),
            "updater_calls": self.updater.calls,
            "counters": dict(self.counters),
            "best_eval": list(self.best_eval),
            "rng": {"torch": torch.get_rng_state(),
                    **({"cuda": torch.cuda.get_rng_state()} if torch.cuda.is_available() else {})},
        }

    def _restore(self) -> None:
        payload = load_checkpoint(self.folder, map_location=next(self.loss.parameters()).device)
        self.loss.load_state_dict(payload["loss"])
        self.optimizer.load_state_dict(payload["optimizer"])
        self.updater.calls = int(payload["updater_calls"])
        self.counters.update(payload["counters"])
        self.best_eval = tuple(payload.get("best_eval", self.best_eval))
        torch.set_rng_state(payload["rng"]["torch"].cpu())
        if "cuda" in payload["rng"] and torch.cuda.is_available():
            torch.cuda.set_rng_state(payload["rng"]["cuda"].cpu())
        self.collector.total_transitions = int(self.counters["env_steps"])
        dropped = self.logger.truncate_after(int(self.counters["rounds"]))
        # New episodes after a resume: the env's generator moves on with the round count.
        self.env.set_seed(self.cfg.seed + 7919 * int(self.counters["rounds"]))
        print(f"resumed {self.folder} at round {self.counters['rounds']} "
              f"({self.counters['episodes']} episodes; {dropped} later log rows dropped)")

    def checkpoint(self) -> Path:
        return save_checkpoint(self.folder, self.state())

    def save_if_best(self, result: dict[str, float]) -> bool:
        """Keep the policy of the best greedy evaluation so far (success rate, then return) in
        ``best_policy.pt``: SAC's last policy is not always its best (``load_policy`` reads it)."""
        score = (result["success_rate"], result["return"])
        if score <= self.best_eval:
            return False
        self.best_eval = score
        state = self.state()
        save_checkpoint(self.folder / BEST_POLICY, {
            k: state[k] for k in ("config", "specs", "policy", "counters", "best_eval")})
        return True

    # ------------------------------------------------------------------ steps
    def update(self, n: int):
        """``n`` gradient updates; returns the mean of the loss TensorDict (on device)."""
        self.loss.train()
        acc = None
        for _ in range(n):
            losses = self.update_step(self.replay.sample())
            self.updater.step()
            acc = losses.detach() if acc is None else acc + losses.detach()
        self.counters["updates"] += n
        return None if acc is None else acc / n

    def evaluate(self) -> dict[str, float]:
        self.loss.eval()
        return summarize(greedy_rollout(self.eval_env, self.policy, self.cfg.train.eval_episodes))

    # ------------------------------------------------------------------ loop
    _stop_requested = False

    @contextlib.contextmanager
    def _graceful_interrupt(self):
        """While running: the first SIGINT asks the loop to stop after this round (with a
        checkpoint); a second one raises KeyboardInterrupt as usual. Main thread only."""
        if threading.current_thread() is not threading.main_thread():
            yield
            return

        def handler(signum, frame):
            if self._stop_requested:
                raise KeyboardInterrupt
            self._stop_requested = True
            tqdm.write("interrupt: finishing this round, then a checkpoint (Ctrl-C again to stop now)")

        previous = signal.signal(signal.SIGINT, handler)
        try:
            yield
        finally:
            signal.signal(signal.SIGINT, previous)

    def run(self) -> dict:
        self._stop_requested = False
        with self._graceful_interrupt():
            return self._run()

    def _run(self) -> dict:
        cfg, c = self.cfg, self.counters
        tc, oc = cfg.train, cfg.optim
        window: list[dict] = []  # episodes since the last log row
        recent: list[dict] = []  # last 20 episodes, for the progress bar
        loss_sum, loss_rounds, reward_sum, reward_n = None, 0, {}, 0
        t_collect = t_update = 0.0
        bar = tqdm(total=tc.episodes, initial=min(c["episodes"], tc.episodes), unit="ep",
                   disable=not tc.progress, dynamic_ncols=True)
        start = time.perf_counter() - c["elapsed_s"]
        sync = torch.cuda.synchronize if self.loss.sac.log_alpha.is_cuda else (lambda: None)
        last_eval = None
        while c["episodes"] < tc.episodes:
            self.loss.eval()
            fraction = cfg.curriculum.fraction(c["episodes"])
            if fraction < 1.0 or cfg.curriculum.episodes > 0:
                self.env.set_obstacle_fraction(fraction)
            t0 = time.perf_counter()
            stats = self.collector.collect(cfg.collect.episodes_per_round,
                                           cfg.collect.max_steps_per_round)
            t1 = time.perf_counter()
            finished = len(stats.episodes)
            episodes_before = c["episodes"]
            c["episodes"] += finished
            c["env_steps"] += stats.transitions
            n_updates = oc.updates_per_episode * finished
            if oc.max_updates_per_round:
                n_updates = min(n_updates, oc.max_updates_per_round)
            if len(self.replay) < max(oc.min_replay, oc.batch_size):
                n_updates = 0
            losses = self.update(n_updates)
            sync()
            t2 = time.perf_counter()
            t_collect, t_update = t_collect + (t1 - t0), t_update + (t2 - t1)
            c["rounds"] += 1
            window += stats.episodes
            recent = (recent + stats.episodes)[-20:]
            if losses is not None:
                loss_sum = losses if loss_sum is None else loss_sum + losses
                loss_rounds += 1
            for k, v in stats.reward_terms.items():
                reward_sum[k] = reward_sum.get(k, 0.0) + v
            reward_n += stats.transitions

            def crossed(every):
                return every > 0 and c["episodes"] // every > episodes_before // every

            done = c["episodes"] >= tc.episodes
            stop = self._stop_requested
            do_eval = self.eval_env is not None and (crossed(tc.eval_every) or done)
            do_ckpt = crossed(tc.checkpoint_every) or done or stop
            if do_eval or do_ckpt or c["rounds"] % tc.log_every == 0:
                row = {f"train/{k}": float(c[k]) for k in ("episodes", "env_steps", "updates")}
                row["train/replay_size"] = float(len(self.replay))
                row["train/obstacle_fraction"] = fraction
                for k, v in summarize(window).items():
                    if k != "episodes" and f"train/{k}" in self.logger.keys:
                        row[f"train/{k}"] = v
                if loss_sum is not None:
                    row.update({f"loss/{k}": float(v) / loss_rounds
                                for k, v in loss_sum.items() if f"loss/{k}" in self.logger.keys})
                row.update({f"reward/{k}": float(v) / max(reward_n, 1)
                            for k, v in reward_sum.items() if f"reward/{k}" in self.logger.keys})
                c["elapsed_s"] = time.perf_counter() - start
                row.update({"time/collect_s": t_collect, "time/update_s": t_update,
                            "time/updates_per_s": (c["updates"] - self._last_updates)
                            / max(t_update, 1e-9),
                            "time/env_steps_per_s": reward_n / max(t_collect, 1e-9),
                            "time/elapsed_s": c["elapsed_s"]})
                if do_eval:
                    last_eval = self.evaluate()
                    self.save_if_best(last_eval)
                    row.update({f"eval/{k}": v for k, v in last_eval.items()
                                if f"eval/{k}" in self.logger.keys})
                self.logger.log(row, c["rounds"])
                if do_ckpt:
                    self.checkpoint()
                self._last_updates = c["updates"]
                window, loss_sum, loss_rounds, reward_sum, reward_n = [], None, 0, {}, 0
                t_collect = t_update = 0.0
            bar.update(min(c["episodes"], tc.episodes) - bar.n)
            if recent:
                s = summarize(recent)
                bar.set_postfix(sr=f"{s['success_rate']:.2f}", ret=f"{s['return']:.1f}",
                                upd=c["updates"], refresh=False)
            if stop:
                break
        bar.close()
        self.logger.close()
        png = plot_learning_curve(self.logger.path, self.folder / "learning_curve.png")
        return {"folder": str(self.folder), "counters": dict(c), "eval": last_eval,
                "interrupted": c["episodes"] < tc.episodes,
                "best_eval": {"success_rate": self.best_eval[0], "return": self.best_eval[1]},
                "learning_curve": str(png)}

    _last_updates = 0


def print_summary(summary: dict) -> None:
    c = summary["counters"]
    print(f"finished {c['episodes']} episodes, {c['env_steps']} env steps, {c['updates']} "
          f"updates in {c['elapsed_s']:.0f} s -> {summary['folder']}")
    if summary.get("eval"):
        e = summary["eval"]
        print(f"greedy eval over {int(e['episodes'])} episodes: success {e['success_rate']:.2f}, "
              f"crash {e['crash_rate']:.2f}, timeout {e['timeout_rate']:.2f}, "
              f"SPL {e['spl']:.2f}, return {e['return']:.1f}")
    best = summary.get("best_eval")
    if best and best["success_rate"] >= 0:
        print(f"best greedy eval: success {best['success_rate']:.2f}, return "
              f"{best['return']:.1f} (policy in {summary['folder']}/{BEST_POLICY})")
    print(f"learning curve: {summary['learning_curve']}")
    if summary.get("interrupted"):
        print(f"interrupted: checkpoint written at round {c['rounds']}; continue with "
              f"--resume {summary['folder']}")
