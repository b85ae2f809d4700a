# Node parameters of bags/panda_payload: the simulated Panda carried a 2 kg payload at
# panda_hand_tcp (recorded in the bag on /simulation/info). Replay with
#   reachable-space replay bags/panda_payload OUT --params config/panda.yaml --params bags/panda_payload.params.yaml
/**:
  ros__parameters:
    payload:
      mass: 2.0
