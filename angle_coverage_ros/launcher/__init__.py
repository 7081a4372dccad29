"""angle-coverage-launch: the supervisor of the node processes (supervisor.py), the MCAP
recorder (recorder.py), a ROS run back into a MissionRecord (decode.py), the run itself
(mission.py) and its command line (cli.py)."""
