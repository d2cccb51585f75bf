"""Recordings from real rigs into aclab (docs/interchange.md "Recordings from real rigs"): a ROS 1/ROS 2 bag
(rosbags), an XDF file (pyxdf) or a CSV file, mapped by the user (mapping.py), resampled to 1 kHz
(resample.py), completed from the chosen task's geometry and stored with source "device" (store.py)."""
