"""Dynamic roadmaps: one roadmap per robot, built once and cached, invalidated per workspace (compiled, certified).

``roadmap`` builds it (free of self-collision and the table), ``cache`` stores it, ``validity`` removes what a
workspace's obstacles block and appends a query's own vertices, ``kernels`` holds the compiled loops and
``reference`` their readable numpy twins. Used by the planner's roadmap repair, the ``drm`` benchmark row and the
dataset labeller.
"""
