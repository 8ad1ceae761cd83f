"""The seam between the method and a robot, at the bottom of the package: what a backend is
asked to run (``SubtaskPlan`` with its ``SetpointTrajectory``), what it returns
(``TrialRecord``), the ``Backend`` protocol and the ``Cell`` / ``TrialCell`` protocols, and the
pose conventions they all carry (``rotations``). No implementation lives here: ``sim`` and
``franka`` are its peers, ``skill`` and everything above use only this."""
