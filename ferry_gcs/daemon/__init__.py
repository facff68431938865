"""The ground station's tour loop: propose → push → fly → collect → learn → persist, per tour.

- ``store``: the run folder (trials.jsonl with fsync, atomic checkpoints, resume);
- ``tour_setup``: what one tour pushes (clamped waypoints, mission items, node/radio params);
- ``flight``: flying one tour over MAVLink through ``ferry_gcs.mavlink``;
- ``service``: ``LearningDaemon``, the loop itself, retries and resume;
- ``sitl_process``: the bundled ``ferry-sitl serve`` child process;
- ``records``, ``metrics``, ``plots``, ``export``: JSON forms, metrics.csv, figures, WPL/.plan.

Never imports ``sitl_sim`` (the simulator is a black box behind MAVLink).
"""
