"""scratch (not committed): train with train.policy_average and ALSO evaluate the live policy at
every validation on the same episodes, keeping its best as best_live.pt (what the plain run keeps).
Training is the same either way, so each run pairs the two selection rules on one trajectory."""
import contextlib, csv, json, sys
from pathlib import Path

from sacfae.cli import train_main
from sacfae import trainer as T
from sacfae.checkpoint import save_checkpoint

_orig = T.Trainer.evaluated_policy


@contextlib.contextmanager
def evaluated_policy(self):
    folder = Path(self.folder)
    live = self.evaluate() if self.average is None else self._fly(self.cfg.train.eval_episodes, self.cfg.seed + T.EVAL_SEED_OFFSET)
    best_file = folder / "best_live.json"
    best = json.loads(best_file.read_text()) if best_file.exists() else [-1.0, -1e30]
    score = [live["success_rate"], live["return"]]
    with open(folder / "live_evals.csv", "a") as f:
        csv.writer(f).writerow([int(self.counters["episodes"]), live["success_rate"], live["return"]])
    if score > best:
        state = self.state()
        save_checkpoint(folder / "best_live.pt", {"config": state["config"], "specs": state["specs"],
                        "policy": self._policy_state(), "counters": state["counters"], "best_eval": score})
        best_file.write_text(json.dumps(score))
    with _orig(self):
        yield


T.Trainer.evaluated_policy = evaluated_policy
sys.exit(train_main(sys.argv[1:]))
