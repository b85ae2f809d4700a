# Replay parameters of the bag tests and their goldens (test/data/bag_replay_golden.json):
# the node's defaults (config/panda.yaml) at a 20 Hz tick rate, so each 30 s bag computes
# about 600 polytopes (the tick-policy path) and the suite stays fast.
/**:
  ros__parameters:
    rate: 20.0
