"""Algorithm 1 of the paper: collect from N envs, then 200 gradient updates per finished episode;
logging, periodic greedy evaluation, atomic checkpoints and resume.

One *round* reads top to bottom in :meth:`Trainer.run`: **schedule** (the curriculum thins the
training forests) -> **collect** (:meth:`Collector.collect` until
``collect.episodes_per_round`` episodes have finished) -> **update**
(``optim.updates_per_episode × finished`` updates, capped by ``optim.max_updates_per_round``; none
before the replay holds ``optim.min_replay``) -> **log** (a row every ``train.log_every`` rounds,
and whenever an evaluation or a checkpoint is due) -> **evaluate** (every ``train.eval_every``
episodes from ``train.eval_after`` on, and at the end: greedy flights on fixed seeded episodes, the best policy kept as ``best_policy.pt``) ->
**checkpoint** (every ``train.checkpoint_every`` episodes, at the end and on Ctrl-C). With
``train.revalidate_top`` the policies of the best few evaluations are kept in memory (and in the
checkpoint), and once training is done each flies ``train.revalidate_episodes`` fresh episodes
(``REVALIDATE_SEED_OFFSET``); the best over all its episodes becomes ``best_policy.pt``. With
``train.policy_average`` every update also moves a moving average of the acting networks
(:class:`PolicyAverage`), and the evaluations fly and keep that averaged policy instead. Networks act
in ``eval()`` mode (BatchNorm running statistics) and train in ``train()`` mode.

Hot path: loss terms are accumulated on the device; values reach the host once per log row.

Resume, exactly what it restores: networks, targets, α, the optimizer, the target-update count,
the counters, the best evaluation and torch's global RNG. What it does not: the replay (the
paper's 25,600 transitions are ~3.9 GB; a resumed run refills it before updating again) and the
env's episode stream (the env is re-seeded with ``seed + RESUME_SEED_STRIDE × rounds``, so new
episodes follow, not the ones the killed run would have flown). A resumed run is therefore a valid
continuation, not a bit-identical replay of an uninterrupted one. The CSV is cut back to the
checkpoint's round, so no row is lost or duplicated. A first Ctrl-C (SIGINT) or SIGTERM (what a
cluster scheduler or ``docker stop`` sends) lets the current round finish, then logs a row, writes
a checkpoint and returns (``interrupted`` and ``stopped_by`` in the summary); a second one stops at
once with ``SystemExit(128 + signal)`` (130 / 143), no traceback, the last checkpoint kept.
"""

from __future__ import annotations

import contextlib
import heapq
import signal
import threading
import time

import torch
from torchrl import timeit
from tqdm.auto import tqdm

from .checkpoint import BEST_POLICY_NAME as BEST_POLICY
from .checkpoint import load_checkpoint, save_checkpoint
from .builders import build_collector
from .config import Config, config_to_dict, save_config
from .envs.rewards import REWARD_TERMS
from .loss import LOSS_KEYS, set_learning_rate, total_loss
from .metrics import summarize
from .rollout import fly_wave
from .run_folder import RunFolder
from .run_log import RunLogger, plot_learning_curve

__all__ = ["BEST_POLICY", "EVAL_SEED_OFFSET", "PolicyAverage", "REVALIDATE_SEED_OFFSET", "RESUME_SEED_STRIDE",
           "Trainer", "make_update_step", "log_keys"]

EVAL_SEED_OFFSET = 10_000
"""The periodic evaluation's episodes come from seeds ``seed + EVAL_SEED_OFFSET + wave``: other
forests than training's, the same ones at every evaluation (so evaluations compare)."""
REVALIDATE_SEED_OFFSET = 20_000
"""The re-validation's episodes (``train.revalidate_top``) come from seeds
``seed + REVALIDATE_SEED_OFFSET + wave``: forests neither training nor the periodic evaluation flew."""
RESUME_SEED_STRIDE = 7919
"""A resumed run re-seeds its env with ``seed + RESUME_SEED_STRIDE × rounds`` (a prime: the
streams of different resume points do not line up)."""
PROGRESS_WINDOW = 20
"""Episodes the progress bar's success rate and return average over."""
TRAIN_KEYS = ("episodes", "env_steps", "updates", "success_rate", "crash_rate", "timeout_rate",
              "return", "length", "mean_speed", "replay_size", "obstacle_fraction", "goal_radius")
EVAL_KEYS = ("success_rate", "crash_rate", "timeout_rate", "return", "length", "spl", "mean_speed")
LOSS_LOG = (*LOSS_KEYS, "alpha", "entropy", "td_error", "reconstruction_mse")
TIME_KEYS = ("collect_s", "update_s", "updates_per_s", "env_steps_per_s", "elapsed_s")


def make_update_step(loss, optimizer, *, compile: bool = False, cudagraphs: bool = False,
                     autocast: str = "none", compile_options: dict | None = None):
    """``step(batch) -> detached loss TensorDict``: forward, one backward of the summed terms,
    one optimizer step. The target update stays outside (its every-2 schedule is host control
    flow, which a CUDA graph cannot hold).

    ``compile``: ``torch.compile`` of the loss computation only (backward and step break graphs);
    ``compile_options``: its ``options`` (inductor's, e.g. ``{"fallback_random": True}``: random
    ops through ATen's generator instead of inductor's own; the CUDA-graph test uses it).
    ``cudagraphs``: the whole step as one CUDA graph (tensordict's ``CudaGraphModule``; needs a
    CUDA device and an optimizer built with ``capturable=True``). ``autocast="bf16"``: bf16
    autocast around the loss computation.
    """
    if compile_options is not None and not compile:
        raise ValueError("compile_options are torch.compile's options: they need compile=True")
    compute = torch.compile(loss, options=compile_options) if compile else loss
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


class _RowWindow:
    """What happened since the last log row: episodes, summed losses and reward terms."""

    def __init__(self):
        self.episodes, self.loss_sum, self.loss_rounds, self.reward_sum = [], None, 0, {}
        self.transitions = self.updates = 0

    def add(self, stats, losses, updates: int) -> None:
        self.episodes += stats.episodes
        self.updates += updates
        if losses is not None:
            self.loss_sum = losses if self.loss_sum is None else self.loss_sum + losses
            self.loss_rounds += 1
        for k, v in stats.reward_terms.items():
            self.reward_sum[k] = self.reward_sum.get(k, 0.0) + v
        self.transitions += stats.transitions


class PolicyAverage:
    """An exponential moving average of modules' state (``train.policy_average``): after each
    update, every floating tensor of the state (weights and BatchNorm statistics) moves
    ``1 - decay`` of the way to the live one; integer buffers (BatchNorm's batch count) are
    copied. Starts from the live state."""

    def __init__(self, modules: dict, decay: float):
        self.decay = decay
        live = {name: m.state_dict() for name, m in modules.items()}  # views of the live storage
        self.state = {name: {k: v.detach().clone() for k, v in sd.items()} for name, sd in live.items()}
        pairs = [(self.state[n][k], v) for n, sd in live.items() for k, v in sd.items()]
        self._avg = [a for a, v in pairs if v.is_floating_point()]
        self._src = [v for a, v in pairs if v.is_floating_point()]
        self._copy = [(a, v) for a, v in pairs if not v.is_floating_point()]

    @torch.no_grad()
    def update(self) -> None:
        for a, v in zip(self._avg, self._src):
            a.lerp_(v, 1.0 - self.decay)
        for a, v in self._copy:
            a.copy_(v)

    def load_state_dict(self, state: dict) -> None:
        for name, sd in state.items():
            for k, v in sd.items():
                self.state[name][k].copy_(v)


class Trainer:
    """Runs Algorithm 1 for ``cfg.train.episodes`` finished episodes into the locked ``run`` folder."""

    def __init__(self, cfg: Config, run: RunFolder, *, env, eval_env, agent, loss, optimizer, updater,
                 replay, policy):
        self.cfg, self.run_folder, self.folder = cfg, run, run.path
        self.env, self.eval_env, self.agent = env, eval_env, agent
        self.loss, self.optimizer, self.updater = loss, optimizer, updater
        self.replay, self.policy = replay, policy
        self.counters = {"rounds": 0, "episodes": 0, "env_steps": 0, "updates": 0, "elapsed_s": 0.0}
        self.update_step = make_update_step(loss, optimizer, compile=cfg.train.compile,
                                            cudagraphs=cfg.train.cudagraphs, autocast=cfg.train.autocast)
        self.best_eval = (-1.0, -float("inf"))  # (success rate, return) of the best evaluation
        self.candidates: list[dict] = []  # the best train.revalidate_top evaluations' policies
        self.revalidation: list[dict] | None = None  # what re-validating them gave, once done
        self.average = (PolicyAverage({"encoder": agent.encoder, "actor": agent.actor}, cfg.train.policy_average)
                        if cfg.train.policy_average else None)
        self._stop_requested = False
        self._cuda = self.loss.sac.log_alpha.is_cuda
        if run.resumed:
            self._restore()
        self.collector = self._make_collector()
        self.logger = RunLogger(self.folder, log_keys(), cfg.train.tensorboard,
                                resume_step=int(self.counters["rounds"]) if run.resumed else None)
        if run.resumed:
            print(f"resumed {self.folder} at round {self.counters['rounds']} ({self.counters['episodes']} episodes; "
                  f"{self.logger.dropped} later log rows dropped)")
        save_config(cfg, self.folder / "config.json")

    # ------------------------------------------------------------------ state
    def state(self) -> dict:
        return {
            "config": config_to_dict(self.cfg),
            "specs": self.agent.specs.to_dict(),
            "policy": self._policy(),
            "loss": self.loss.state_dict(),
            "optimizer": self.optimizer.state_dict(),
            "updater_calls": self.updater.calls,
            "counters": dict(self.counters),
            "best_eval": list(self.best_eval),
            "candidates": self.candidates,
            "revalidation": self.revalidation,
            "policy_average": None if self.average is None else self.average.state,
            "rng": {"torch": torch.get_rng_state(),
                    **({"cuda": torch.cuda.get_rng_state()} if torch.cuda.is_available() else {})},
        }

    def _restore(self) -> None:
        payload = load_checkpoint(self.folder, map_location=next(self.loss.parameters()).device)
        self.loss.load_state_dict(payload["loss"])
        self.optimizer.load_state_dict(payload["optimizer"])
        self.updater.calls = int(payload["updater_calls"])
        self.counters.update(payload["counters"])
        self.best_eval = tuple(payload["best_eval"])
        self.candidates = list(payload.get("candidates", []))  # absent in checkpoints from before the key
        self.revalidation = payload.get("revalidation")
        if self.average is not None:
            self.average.load_state_dict(payload["policy_average"])
        torch.set_rng_state(payload["rng"]["torch"].cpu())
        if "cuda" in payload["rng"] and torch.cuda.is_available():
            torch.cuda.set_rng_state(payload["rng"]["cuda"].cpu())
        self.env.set_seed(self.cfg.seed + RESUME_SEED_STRIDE * int(self.counters["rounds"]))

    def _make_collector(self):
        """``collect.backend``: the local loop, or Ray workers (re-seeded and with the random
        warm-up left over, as the local env, on resume): :func:`sacfae.builders.build_collector`."""
        rounds = int(self.counters["rounds"])
        return build_collector(self.cfg, self.env, self.policy, self.replay,
                               transitions_done=int(self.counters["env_steps"]),
                               seed=self.cfg.seed + RESUME_SEED_STRIDE * rounds)

    def checkpoint(self):
        return save_checkpoint(self.folder, self.state())

    def save_if_best(self, result: dict[str, float]) -> bool:
        """Keep the policy of the best greedy evaluation so far (success rate, then return) in
        ``best_policy.pt``: SAC's last policy is not always its best (``load_policy`` reads it)."""
        score = (result["success_rate"], result["return"])
        if score <= self.best_eval:
            return False
        self.best_eval = score
        self._write_best(self._policy(), self.counters, score)
        return True

    def _write_best(self, policy: dict, counters: dict, score) -> None:
        """``best_policy.pt``: the run's config and specs with one policy, its counters and score."""
        save_checkpoint(self.folder / BEST_POLICY, {
            "config": config_to_dict(self.cfg), "specs": self.agent.specs.to_dict(), "policy": policy,
            "counters": dict(counters), "best_eval": list(score)})

    def _policy(self) -> dict:
        """The acting networks' state dicts (weights and BatchNorm statistics; live tensors)."""
        return {"encoder": self.agent.encoder.state_dict(), "actor": self.agent.actor.state_dict()}

    def _policy_state(self) -> dict:
        """:meth:`_policy`, copied to the host."""
        return {name: {k: v.detach().cpu().clone() for k, v in sd.items()} for name, sd in self._policy().items()}

    def _load_policy_state(self, policy: dict) -> None:
        self.agent.encoder.load_state_dict(policy["encoder"])
        self.agent.actor.load_state_dict(policy["actor"])

    @contextlib.contextmanager
    def evaluated_policy(self):
        """The networks as the evaluations fly them: the moving average swapped in for the block
        (``train.policy_average``), else the live ones; the live state is back afterwards."""
        if self.average is None:
            yield
            return
        live = self._policy_state()
        self._load_policy_state(self.average.state)
        try:
            yield
        finally:
            self._load_policy_state(live)

    def keep_candidate(self, result: dict[str, float]) -> None:
        """Hold this evaluation's policy if it is among the best ``train.revalidate_top`` so far
        (success rate, then return; the earlier one wins a tie)."""
        top = self.cfg.train.revalidate_top
        if not top:
            return
        self.revalidation = None  # a new round ran: an earlier re-validation no longer covers the run
        candidate = {"episodes": int(self.counters["episodes"]), "success_rate": float(result["success_rate"]),
                     "return": float(result["return"]), "counters": dict(self.counters),
                     "policy": self._policy_state()}
        self.candidates = heapq.nlargest(top, [*self.candidates, candidate],
                                         key=lambda c: (c["success_rate"], c["return"], -c["episodes"]))

    def revalidate(self) -> list[dict]:
        """Fly every held policy on ``train.revalidate_episodes`` fresh episodes; keep in
        ``best_policy.pt`` the one with the best success rate (then return) over all the episodes
        it flew, the periodic evaluation's and these. The networks end as they were (the last
        policy, which the checkpoint holds). Returns one row per candidate, best first."""
        tc = self.cfg.train
        last, rows = self._policy_state(), []
        try:
            for candidate in self.candidates:
                self._load_policy_state(candidate["policy"])
                fresh = self._fly(tc.revalidate_episodes, self.cfg.seed + REVALIDATE_SEED_OFFSET)
                n0, n1 = tc.eval_episodes, tc.revalidate_episodes
                rows.append({"episodes": candidate["episodes"],
                             "evaluation_success_rate": candidate["success_rate"],
                             "revalidation_success_rate": fresh["success_rate"],
                             "success_rate": (n0 * candidate["success_rate"] + n1 * fresh["success_rate"]) / (n0 + n1),
                             "return": (n0 * candidate["return"] + n1 * fresh["return"]) / (n0 + n1),
                             "episodes_flown": n0 + n1, "kept": False})
        finally:
            self._load_policy_state(last)
        if not rows:
            return rows
        order = sorted(range(len(rows)), key=lambda i: (-rows[i]["success_rate"], -rows[i]["return"],
                                                        rows[i]["episodes"]))
        rows = [rows[i] for i in order]
        rows[0]["kept"] = True
        chosen = self.candidates[order[0]]
        self._write_best(chosen["policy"], chosen["counters"], (rows[0]["success_rate"], rows[0]["return"]))
        return rows

    # ------------------------------------------------------------------ the steps of a round
    def schedule(self) -> float:
        """Apply the curriculum for the coming round (thinner forests, nearer goals); returns the
        training forests' obstacle share."""
        cur, done = self.cfg.curriculum, self.counters["episodes"]
        fraction = cur.fraction(done)
        self.collector.schedule(fraction if cur.thins_forests else None,
                                cur.goal_radius(done, self.cfg.env.task.goal_radius) if cur.shortens_goals else None)
        return fraction

    def collect(self):
        self.loss.eval()
        with timeit("collect"):
            stats = self.collector.collect(self.cfg.collect.episodes_per_round, self.cfg.collect.max_steps_per_round)
        self.counters["episodes"] += len(stats.episodes)
        self.counters["env_steps"] += stats.transitions
        return stats

    def update(self, finished: int):
        """The round's updates for ``finished`` episodes; the mean loss TensorDict (on device) or None."""
        oc = self.cfg.optim
        n = oc.updates_per_episode * finished
        if oc.max_updates_per_round:
            n = min(n, oc.max_updates_per_round)
        if len(self.replay) < max(oc.min_replay, oc.batch_size):
            n = 0
        self.loss.train()
        if oc.lr_end is not None:
            set_learning_rate(self.optimizer, oc.group_lrs(self.counters["episodes"], self.cfg.train.episodes))
        acc = None
        with timeit("update", sync=self._cuda):
            for _ in range(n):
                losses = self.update_step(self.replay.sample())
                self.updater.step()
                if self.average is not None:
                    self.average.update()
                acc = losses if acc is None else acc + losses
        self.counters["updates"] += n
        return None if acc is None else acc / n

    def evaluate(self) -> dict[str, float]:
        """Greedy flights on ``train.eval_episodes`` fixed seeded episodes (``EVAL_SEED_OFFSET``)."""
        return self._fly(self.cfg.train.eval_episodes, self.cfg.seed + EVAL_SEED_OFFSET)

    def _fly(self, episodes: int, first_seed: int) -> dict[str, float]:
        """Greedy flights on ``episodes`` episodes of the evaluation env, wave ``w`` seeded ``first_seed + w``."""
        self.loss.eval()
        n = self.eval_env.batch_size[0]
        flights, wave = [], 0
        while len(flights) < episodes:
            count = min(n, episodes - len(flights))
            flights += fly_wave(self.eval_env, self.policy, count, seed=first_seed + wave)
            wave += 1
        return summarize([f.stats for f in flights], self.cfg.env.task.success_radius)

    def log_row(self, window: _RowWindow, fraction: float, evaluation: dict | None) -> None:
        c, times = self.counters, timeit.todict(percall=False)
        row = {f"train/{k}": float(c[k]) for k in ("episodes", "env_steps", "updates")}
        row["train/replay_size"] = float(len(self.replay))
        row["train/obstacle_fraction"] = fraction
        row["train/goal_radius"] = self.env.config.task.goal_radius
        row.update({f"train/{k}": v for k, v in summarize(window.episodes, self.env.config.task.success_radius).items()
                    if k != "episodes" and f"train/{k}" in self.logger.keys})  # the window's count is not the total
        if window.loss_sum is not None:
            row.update({f"loss/{k}": float(v) / window.loss_rounds for k, v in window.loss_sum.items()
                        if f"loss/{k}" in self.logger.keys})
        row.update({f"reward/{k}": float(v) / max(window.transitions, 1) for k, v in window.reward_sum.items()})
        collect_s, update_s = times.get("collect", 0.0), times.get("update", 0.0)
        row.update({"time/collect_s": collect_s, "time/update_s": update_s,
                    "time/updates_per_s": window.updates / max(update_s, 1e-9),
                    "time/env_steps_per_s": window.transitions / max(collect_s, 1e-9),
                    "time/elapsed_s": c["elapsed_s"]})
        if evaluation is not None:
            row.update({f"eval/{k}": v for k, v in evaluation.items() if f"eval/{k}" in self.logger.keys})
        self.logger.log(row, c["rounds"])
        timeit.erase()

    # ------------------------------------------------------------------ the loop
    @contextlib.contextmanager
    def _graceful_interrupt(self):
        """While running: the first SIGINT or SIGTERM asks the loop to stop after this round
        (with a checkpoint); a second one exits at once with ``128 + signal``. Main thread only."""
        if threading.current_thread() is not threading.main_thread():
            yield
            return

        def handler(signum, frame):
            name = signal.Signals(signum).name
            if self._stop_requested:
                tqdm.write(f"{name} again: stopping now; --resume continues from the last checkpoint")
                raise SystemExit(128 + signum)
            self._stop_requested, self.stopped_by = True, name
            again = "Ctrl-C" if signum == signal.SIGINT else name
            tqdm.write(f"{name}: finishing this round, then a checkpoint ({again} again to stop now)")

        previous = {sig: signal.signal(sig, handler) for sig in (signal.SIGINT, signal.SIGTERM)}
        try:
            yield
        finally:
            for sig, old in previous.items():
                signal.signal(sig, old)

    def run(self) -> dict:
        """Train until ``train.episodes`` episodes have finished (or Ctrl-C); returns the summary."""
        cfg, c, tc = self.cfg, self.counters, self.cfg.train
        self._stop_requested, self.stopped_by = False, None
        bar = tqdm(total=tc.episodes, initial=min(c["episodes"], tc.episodes), unit="ep",
                   disable=not tc.progress, dynamic_ncols=True)
        start = time.perf_counter() - c["elapsed_s"]
        window, recent, last_eval = _RowWindow(), [], None
        timeit.erase()
        with self._graceful_interrupt(), contextlib.closing(self.collector):
            while c["episodes"] < tc.episodes:
                before = c["episodes"]
                fraction = self.schedule()
                stats = self.collect()
                updates_before = c["updates"]
                losses = self.update(len(stats.episodes))
                if c["updates"] > updates_before:
                    self.collector.sync_weights()
                c["rounds"] += 1
                window.add(stats, losses, c["updates"] - updates_before)
                recent = (recent + stats.episodes)[-PROGRESS_WINDOW:]
                c["elapsed_s"] = time.perf_counter() - start

                def crossed(every):
                    return every > 0 and c["episodes"] // every > before // every

                done, stop = c["episodes"] >= tc.episodes, self._stop_requested
                evaluate = tc.eval_episodes > 0 and ((crossed(tc.eval_every) and c["episodes"] >= tc.eval_after)
                                                     or done)
                checkpoint = crossed(tc.checkpoint_every) or done or stop
                if evaluate or checkpoint or c["rounds"] % tc.log_every == 0:
                    if evaluate:
                        with self.evaluated_policy():
                            last_eval = self.evaluate()
                            self.save_if_best(last_eval)
                            self.keep_candidate(last_eval)
                    self.log_row(window, fraction, last_eval if evaluate else None)
                    window = _RowWindow()
                    if checkpoint:
                        self.checkpoint()
                bar.update(min(c["episodes"], tc.episodes) - bar.n)
                if recent:
                    s = summarize(recent, cfg.env.task.success_radius)
                    bar.set_postfix(sr=f"{s['success_rate']:.2f}", ret=f"{s['return']:.1f}", upd=c["updates"],
                                    refresh=False)
                if stop:
                    break
            if (tc.revalidate_top and self.revalidation is None and not self._stop_requested
                    and c["episodes"] >= tc.episodes):
                self.revalidation = self.revalidate()
                self.checkpoint()
        bar.close()
        self.logger.close()
        png = plot_learning_curve(self.logger.path, self.folder / "learning_curve.png")
        return {"folder": str(self.folder), "counters": dict(c), "eval": last_eval,
                "interrupted": c["episodes"] < tc.episodes, "stopped_by": self.stopped_by,
                "best_eval": {"success_rate": self.best_eval[0], "return": self.best_eval[1]},
                "revalidation": self.revalidation,
                "learning_curve": str(png)}
