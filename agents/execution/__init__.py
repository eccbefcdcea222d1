"""Execution: how a planned path becomes motion in the env.

* :mod:`agents.execution.smoothing`: segmented cubic B-spline corner smoothing under a
  curvature bound (the paper's Section on smoothing).
* :mod:`agents.execution.speed`: the paper's adaptive speed rule (slow near obstacles and
  through corners) and travel time.
* :mod:`agents.execution.tracking`: the path trackers that drive the robot in the env.
* :mod:`agents.execution.dose_speed`: dose-optimal speed profiles (an LP over the path).
* :mod:`agents.execution.constant_time`: the ``constant-time`` control (the adaptive run's
  time at one constant speed).
* :mod:`agents.execution.executors`: the five named executors (``raw``, ``spline``,
  ``adaptive``, ``constant-time``, ``dose-optimal``) the experiments score planners under.
* :mod:`agents.execution.rollout`: one evaluation loop for every agent acting in the env.
"""
