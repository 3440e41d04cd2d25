"""Map-based planner baselines, flown in the same harness as the learned policies: the paper's
FAST-Planner and EGO-Planner rows of Table 2, in this project's own implementations.

Data flow (batched over the N envs, torch, on the env's device)::

    depth frame (10 Hz) + odometry --occupancy.py--> log-odds grid --edt.py--> signed distance window
    goal (body frame)  --policy.py: receding local goal
        EGO-style:  straight-line init ----------------------------> optimize.py (B-spline, bspline.py)
        FAST-style: search.py (kinodynamic primitives) -> reference -> optimize.py
    spline --policy.py: tracker--> velocity / yaw-rate commands --env's command map--> action (20 Hz)

Files: ``edt.py`` exact distance transform; ``occupancy.py`` the map; ``bspline.py`` uniform cubic
B-splines; ``optimize.py`` the gradient-based trajectory optimisation; ``search.py`` the
kinodynamic front end; ``policy.py`` the two planners as TensorDict policies.

References for the methods: B. Zhou, F. Gao, L. Wang, C. Liu, S. Shen, "Robust and Efficient
Quadrotor Trajectory Generation for Fast Autonomous Flight", IEEE RA-L 4(4), 2019 (FAST-Planner);
X. Zhou, Z. Wang, H. Ye, C. Xu, F. Gao, "EGO-Planner: An ESDF-free Gradient-based Local Planner for
Quadrotors", IEEE RA-L 6(2), 2021. These are re-implementations of the methods' ideas at this
simulator's scale, not the authors' code: tables name them "EGO-style planner (ours)" and
"FAST-style planner (ours)", and REPRODUCTION.md lists every parameter.
"""

from .occupancy import MapConfig, OccupancyMap
from .optimize import OptimizerConfig
from .policy import EGOPlanner, FastPlanner, MapPlanner, PlannerConfig
from .search import SearchConfig

__all__ = ["EGOPlanner", "FastPlanner", "MapConfig", "MapPlanner", "OccupancyMap", "OptimizerConfig",
           "PlannerConfig", "SearchConfig"]
