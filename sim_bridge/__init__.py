"""sim_bridge: MuJoCo simulation of the LWR 4+, scenario playback and sim time."""
