"""Running the stack: the demo supervisor and the ament (``ros2 run``) install."""
