"""A wall-clock budget for a training run that ends with an evaluation.

``PPOConfig.time_budget_s`` is the wall time of the whole :func:`~agents.learners.ppo.
train_ppo` call: set-up, training, the learning-curve evaluations and the final one. Two
rules keep it:

* **Stop training early enough.** Training stops at the first environment step after which
  ``now + (the next gradient update) + (the final evaluation)`` would pass the deadline. The
  next update's time is the last update's measured time (0 before the first); the final
  evaluation's is the last evaluation's measured time, or, before any, the worst case of the
  tasks at the measured seconds per environment step of training (every task running to its
  horizon; training steps include the policy's forward pass, so an evaluation step is not
  slower).
* **Cut an evaluation at the deadline.** An evaluation stops starting episodes once the
  deadline has passed and abandons the episode that runs past it (:class:`Deadline` raises
  :class:`OutOfTime` from the policy's ``predict``); it reports the episodes it finished.

So a run returns within the budget plus one environment step, one policy call and the saving
of the policy, whatever the estimates: they only decide how much of the budget is left for the
final evaluation.
"""

from __future__ import annotations

import math
import time


class OutOfTime(Exception):
    """Raised inside an evaluation episode that runs past its deadline (caught by the
    evaluation, which drops the episode)."""


class Deadline:
    """A policy proxy whose ``predict`` raises :class:`OutOfTime` after ``deadline`` (a
    ``time.perf_counter()`` value); every other attribute is the wrapped policy's."""

    def __init__(self, policy, deadline: float) -> None:
        self._policy = policy
        self._deadline = float(deadline)

    def predict(self, *args, **kwargs):
        if time.perf_counter() > self._deadline:
            raise OutOfTime
        return self._policy.predict(*args, **kwargs)

    def __getattr__(self, name):
        return getattr(self._policy, name)


class TrainingBudget:
    """The deadline of a run and the estimates that decide when training stops (module
    docstring). ``budget_s=None``: no deadline (``should_stop`` is always False).

    Args:
        budget_s: the run's wall time in seconds, from ``t0``.
        t0: the run's start, a ``time.perf_counter()`` value (default: now).
    """

    def __init__(self, budget_s: float | None, t0: float | None = None) -> None:
        self.t0 = time.perf_counter() if t0 is None else float(t0)
        self.deadline = math.inf if budget_s is None else self.t0 + float(budget_s)
        self.last_update_s = 0.0
        self.last_eval_s: float | None = None
        self._step_s = 0.0
        self._steps = 0

    def note_update(self, seconds: float) -> None:
        """The measured time of a gradient update."""
        self.last_update_s = float(seconds)

    def note_eval(self, seconds: float) -> None:
        """The measured time of an evaluation of the final evaluation's tasks."""
        self.last_eval_s = float(seconds)

    def note_steps(self, seconds: float, steps: int) -> None:
        """``steps`` environment steps of training took ``seconds`` (collection time)."""
        self._step_s += float(seconds)
        self._steps += int(steps)

    def eval_estimate(self, worst_case_steps: int) -> float:
        """Seconds the final evaluation is expected to take: the last evaluation's, else
        ``worst_case_steps`` at the measured seconds per training step (0 before any)."""
        if self.last_eval_s is not None:
            return self.last_eval_s
        if self._steps == 0:
            return 0.0
        return worst_case_steps * self._step_s / self._steps

    def should_stop(self, worst_case_steps: int) -> bool:
        """Whether training must stop now to leave time for one more update and the final
        evaluation (of at most ``worst_case_steps`` environment steps)."""
        if math.isinf(self.deadline):
            return False
        reserve = self.last_update_s + self.eval_estimate(worst_case_steps)
        return time.perf_counter() + reserve > self.deadline

    def expired(self) -> bool:
        return time.perf_counter() > self.deadline
