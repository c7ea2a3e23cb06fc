"""Transition recordings as rosbag2 MCAP bags (rosbags, no ROS runtime).

Public API (import from the submodules; this package imports nothing so that ``sslrl --help`` stays fast):

* ``recorder.BagRecorder``: a ``TransitionObserver`` writing every step; topics in ``topics``.
* ``reader.load_bag(path, capacity=None) -> LoadedBag`` (``.buffer`` is a ``FrameReplayBuffer``),
  ``reader.open_bag`` / ``reader.iter_steps`` for streaming, ``reader.BagError`` for bags that do not fit.
* ``info.summarize(path) -> BagSummary``; ``recover.recover_bag(src, dst)`` for killed recordings.
"""
