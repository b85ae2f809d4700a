# Replay parameters of the Dask batch tests (test/test_offline_cluster.py): the node's defaults
# at a 5 Hz tick rate, so each 30 s bag computes about 150 polytopes and the tests stay fast.
/**:
  ros__parameters:
    rate: 5.0
