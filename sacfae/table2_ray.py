"""The Ray backend of ``reproduce_table2.py`` (``--backend ray``): the same stages as the local
backend (:func:`sacfae.table2.stages`), each a Ray task that runs :func:`sacfae.table2.run_stage`,
so the skip / resume logic and the folder layout are the same.

- Resources: ``--cpus-per-stage`` CPUs per task, plus one GPU with ``--device cuda`` (Ray sets
  ``CUDA_VISIBLE_DEVICES``, so each stage sees its own GPU as ``cuda``). Ray runs as many at once
  as the cluster holds.
- Order: an evaluation waits for its training (its task takes the training's result as an
  argument); the reference rows wait for the first training (they fly its env config).
- Failures: a stage whose command fails (:class:`~sacfae.table2.StageError`) or whose worker dies
  is run again up to ``--retries`` times; a retried training resumes from its last checkpoint.
  A stage that still fails is reported with its error, the stages that needed it are reported as
  not run, and every other stage goes on; finished stages are never lost (they are folders on
  disk, and a later run of the same command keeps them).
- Where: ``ray.init()`` on this machine by default, ``--address`` joins a running cluster. On a
  cluster, ``--output`` must be a folder every node sees (a shared file system) and the project
  must be installed on every node.
- Resources the cluster lacks: before submitting anything, a stage's request (CPUs, one GPU with
  ``--device cuda``) is checked against ``ray.cluster_resources()``; one that no node can give
  (``--device cuda`` on a machine without a GPU) stops the grid at once with one line and exit
  code 2, instead of Ray waiting forever for a node that never comes.

``sacfae.table2_stages`` holds what this module shares with ``sacfae.table2`` (which imports this
one): no import cycle.
"""

from __future__ import annotations

import sys

from .table2_stages import Stage, StageError, run_stage


def _stage_task(stage: Stage, label: str, episodes, device: str, threads: int, *needed) -> float:
    """What a Ray worker runs; ``needed`` holds the results of the stages this one waits for."""
    import torch

    torch.set_num_threads(threads)  # as many threads as the CPUs reserved: no oversubscription
    return run_stage(stage, label, episodes, device)


def check_resources(available: dict, cpus: float, gpus: int, device: str) -> None:
    """Exit 2 with one line when one stage asks for more than the cluster holds (Ray would wait
    for it forever)."""
    lacking = [f"{need:g} {name}" for name, need in (("CPU", cpus), ("GPU", gpus))
               if need > 0 and available.get(name, 0) < need]
    if lacking:
        have = f"{available.get('CPU', 0):g} CPUs, {available.get('GPU', 0):g} GPUs"
        hint = " (--device cuda needs a GPU in the cluster; use --device cpu here)" if gpus else " (lower --cpus-per-stage)"
        print(f"error: each stage asks Ray for {' and '.join(lacking)}, but the cluster has {have}{hint}",
              file=sys.stderr, flush=True)
        sys.exit(2)


def run_on_ray(plan: list[Stage], args) -> list:
    """Run ``plan`` as Ray tasks; returns the folders of the stages that produced no result."""
    import ray

    if not ray.is_initialized():
        from .quiet import ray_init_options

        # Stage output is the grid's log, so the workers' lines reach it; Ray's own INFO lines do not.
        ray.init(**{**ray_init_options(args.address), "log_to_driver": True})
    gpus = 1 if str(args.device).startswith("cuda") else 0
    check_resources(ray.cluster_resources(), args.cpus_per_stage, gpus, args.device)
    task = ray.remote(num_cpus=args.cpus_per_stage, num_gpus=gpus, max_retries=args.retries,
                      retry_exceptions=[StageError])(_stage_task)
    threads = max(1, int(args.cpus_per_stage))
    refs, order = {}, []
    for i, stage in enumerate(plan, 1):
        label = f"[{i}/{len(plan)}]"
        needed = [refs[stage.after]] if stage.after in refs else []
        refs[stage.folder] = task.remote(stage, label, args.episodes, args.device, threads, *needed)
        order.append((label, stage))
    print(f"submitted {len(plan)} stages to Ray ({ray.cluster_resources().get('CPU', 0):.0f} CPUs, "
          f"{ray.cluster_resources().get('GPU', 0):.0f} GPUs)", flush=True)
    failed = []
    for label, stage in order:
        try:
            ray.get(refs[stage.folder])
        except ray.exceptions.RayTaskError as err:
            cause = err.cause if getattr(err, "cause", None) is not None else err
            needed_failed = stage.after is not None and stage.after in failed
            if needed_failed:
                print(f"{label} {stage.kind} {stage.folder}: not run, {stage.after} failed", flush=True)
            else:
                print(f"{label} {stage.kind} {stage.folder}: FAILED after {args.retries} retries: {cause}", flush=True)
            failed.append(stage.folder)
        except ray.exceptions.RayError as err:  # a worker or node lost (WorkerCrashedError and kin)
            print(f"{label} {stage.kind} {stage.folder}: FAILED (worker lost): {err}", flush=True)
            failed.append(stage.folder)
    return failed
