"""Sweeps of independent trials (trainings, evaluations) on this machine or a Ray cluster.

>>> from crowdnav_geo.scaleout import Trial, run_trials
>>> trials = [Trial(f"seed{s}", "mypkg.work:train", {"seed": s}, f"runs/seed{s}") for s in range(4)]
>>> outcomes = run_trials(trials, backend="ray", address="auto")  # doctest: +SKIP

``mypkg.work.train(seed, output_dir)`` writes its results and ``card.json`` into ``output_dir``.
"""

from crowdnav_geo.scaleout.runner import BACKENDS, Backend, run_trials
from crowdnav_geo.scaleout.trial import Trial, TrialError, TrialOutcome

__all__ = ["BACKENDS", "Backend", "Trial", "TrialError", "TrialOutcome", "run_trials"]
