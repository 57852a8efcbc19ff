"""Analysis of towed-body motion: the 95% ellipse metric, MCAP recording, bag reading, reports.

Pure cores (no rclpy import): :mod:`tow_analysis.ellipse`, :mod:`tow_analysis.recording`,
:mod:`tow_analysis.recorder`, :mod:`tow_analysis.report`. The ROS node is
:mod:`tow_analysis.recorder_node`; the ``tow`` sub-commands live in ``*_cli.py`` modules.
"""
