"""Ship-motion input, sheave kinematics, the four compensation laws, the winch driver and bring-up.

Sub-modules without ``node`` in their name are pure cores (plain Python and numpy, no rclpy);
``*_node.py`` modules are thin rclpy wrappers around them.
"""

__version__ = "0.1.0"
