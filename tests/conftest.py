"""Shared pytest configuration: ``gpu`` tests skip cleanly without CUDA; one torch thread per
xdist worker."""

import os

# Set before torch loads OpenMP: on a shared, oversubscribed CPU, OpenMP's spinning idle
# threads made small updates ~15x slower (measured: 6 s vs 0.4 s per batch-64 update with
# 2 threads at load 7); passive waiting costs nothing measurable when the cores are free.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

import pytest  # noqa: E402
import torch  # noqa: E402

if os.environ.get("PYTEST_XDIST_WORKER"):
    # One test process per core (pyproject's -n auto): each keeps to one thread instead of all
    # of them fighting over every core.
    torch.set_num_threads(1)


def pytest_collection_modifyitems(config, items):
    if torch.cuda.is_available():
        return
    skip_gpu = pytest.mark.skip(reason="needs a CUDA device")
    for item in items:
        if "gpu" in item.keywords:
            item.add_marker(skip_gpu)
