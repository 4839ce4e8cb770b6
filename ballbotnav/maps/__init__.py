"""Occupancy maps: the grid, ROS map files, images and dynamic obstacles."""
