"""`deixis record`, `replay` and `export`: every Zenoh key of a cell to MCAP and back, and to rosbag2."""
