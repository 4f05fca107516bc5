"""Soak runs: the stack as processes for a long time, memory and CPU of each over time.

``stack`` starts and samples the processes and checks the bag (the test in
tests/integration/test_soak.py and ``make soak``, ``python -m tests.soak``, share it);
``reference`` is the plain rclpy node whose memory is the yardstick.
"""
