"""
rosbag2 MCAP bags: writing (crash-safe), reading, repair, info, checks, plots, export.

No rclpy here: everything but the recorder node works on a laptop with only the bag.
"""
