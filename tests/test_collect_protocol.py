"""Both collectors provide the one collector interface (sacfae.collect.Collector)."""

import inspect

from sacfae.collect import BatchCollector, Collector
from sacfae.collect_ray import RayBatchCollector


def test_both_collectors_provide_every_method_of_the_protocol_with_its_signature():
    methods = {n: inspect.signature(f) for n, f in vars(Collector).items()
               if callable(f) and not n.startswith("_")}
    assert methods, "the protocol lost its methods"
    for cls in (BatchCollector, RayBatchCollector):
        for name, sig in methods.items():
            assert hasattr(cls, name), f"{cls.__name__} has no {name}()"
            theirs = inspect.signature(getattr(cls, name))
            assert list(theirs.parameters) == list(sig.parameters), (cls.__name__, name, theirs, sig)


def test_the_builder_makes_the_local_collector_and_continues_the_warm_up_on_resume():
    """``build_collector`` (what the trainer calls): ``collect.backend="local"`` gives the local loop
    over the given env; a resumed run passes the transitions it has collected, and the random
    warm-up (``optim.init_random_steps``) counts on from there instead of starting over."""
    from sacfae.builders import build_agent, build_collector, build_env, build_policy, build_replay, env_specs
    from sacfae.config import make_config

    cfg = make_config("smoke")
    env = build_env(cfg, "cpu", num_envs=2)
    agent = build_agent(cfg, env_specs(env, cfg.model.normalize_state))
    policy, replay = build_policy(agent), build_replay(cfg, "cpu")
    fresh = build_collector(cfg, env, policy, replay)
    assert isinstance(fresh, BatchCollector)
    assert fresh.env is env and fresh.total_transitions == 0
    assert fresh.random_steps == cfg.optim.init_random_steps
    resumed = build_collector(cfg, env, policy, replay, transitions_done=123, seed=cfg.seed + 7919)
    assert resumed.total_transitions == 123 and resumed.random_steps == cfg.optim.init_random_steps
