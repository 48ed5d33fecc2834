"""ROS 2 bags in and out (the optional dependency ``rosbags``, extra ``[ros]``).

:mod:`tt1d_ctrl.bags.writer` writes a simulated run as an MCAP bag;
:mod:`tt1d_ctrl.bags.messages` holds the messages and the frame conventions.
"""
