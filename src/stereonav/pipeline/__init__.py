"""Orchestration, the top of the package: what puts the parts together.

- :mod:`~stereonav.pipeline.agents`: a method name (+ checkpoint) → its agent, for eval, demo and collection;
- :mod:`~stereonav.pipeline.collect`: demonstrations collected by the expert (or a learner, DAgger) in worker processes;
- :mod:`~stereonav.pipeline.eval_pool`: an evaluation's episodes over worker processes or Ray tasks;
- :mod:`~stereonav.pipeline.workers` and :mod:`~stereonav.pipeline.ray_backend`: the worker processes both share, and Ray;
- :mod:`~stereonav.pipeline.reproduce`: collect → train every method → evaluate → report, resumable.
- :mod:`~stereonav.pipeline.navigator`: ``Navigator``, a trained agent on real rectified stereo pairs (docs/deploy.md),
  with :mod:`~stereonav.pipeline.calibration`, the camera_info calibration files it reads.

Nothing below imports this package; the command line (:mod:`stereonav.cli`) calls into it.
"""
