"""The remote-local split (ReLoD's "Remote-Local"): the actor acts on the robot host from a copy of the policy,
the learner updates on the learner host and sends the policy's weights back at a bounded rate.

``wire`` packs a header and named arrays into bytes (no pickle crosses the link); ``protocol`` holds the
messages, the actor's outbox of unacknowledged items and the learner's exactly-once inbox; ``actor`` and
``learner`` are the two loops. The transport (ROS topics) is ``ros_nodes.split_link``: this package imports no ROS.
"""
