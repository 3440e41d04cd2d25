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
