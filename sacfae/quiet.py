"""How loud the libraries are: TorchRL's and Warp's log levels and Ray's ``init`` options, set in
this one place for every sacfae command (quiet unless ``--verbose``). Standard library only, so
the command lines and the Ray collectors can import it without an import cycle."""

from __future__ import annotations

import logging
import os
import sys
from typing import Any

__all__ = ["quiet_libraries", "ray_init_options"]


def quiet_libraries(verbose: bool = False) -> None:
    """TorchRL's INFO records off, or with ``verbose`` on together with Warp's messages (the
    envs initialise Warp quietly unless ``SACFAE_VERBOSE`` is set: no banner, no module-load
    lines, no "no CUDA driver" warning on a CPU machine)."""
    logging.getLogger("torchrl").setLevel(logging.INFO if verbose else logging.WARNING)
    # TorchRL sets its logger's level from RL_LOGGING_LEVEL when it is imported, which the lazy
    # imports above make later than this call: give it the same level.
    os.environ["RL_LOGGING_LEVEL"] = "INFO" if verbose else os.environ.get("RL_LOGGING_LEVEL", "WARNING")
    if not verbose:  # read when Ray is imported: no autoscaler lines, no colour codes in worker lines
        os.environ.setdefault("RAY_SCHEDULER_EVENTS", "0")
        os.environ.setdefault("RAY_COLOR_PREFIX", "0")
    if verbose:
        os.environ["SACFAE_VERBOSE"] = "1"
        if "warp" in sys.modules:  # initialised already: show what comes from now on
            warp = sys.modules["warp"]
            warp.config.log_level = warp.LOG_INFO


def ray_init_options(address: str | None = None) -> dict[str, Any]:
    """The ``ray.init`` options of every sacfae command (the one place they are set): no
    dashboard; Ray's INFO lines and the workers' output only with ``--verbose``
    (``SACFAE_VERBOSE``, set by :func:`quiet_libraries`)."""
    verbose = bool(os.environ.get("SACFAE_VERBOSE"))
    return {"address": address, "include_dashboard": False, "log_to_driver": verbose,
            "logging_level": logging.INFO if verbose else logging.WARNING}
