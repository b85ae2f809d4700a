"""The live view: a Foxglove WebSocket server fed from the ROS graph (no ROS install needed).

- ``live``: what the demo's live line and the view's status channel show (rates, latency by
  stamp, volume, status), from the messages the view process receives;
- ``server``: the Foxglove WebSocket server (foxglove-sdk), 127.0.0.1 unless asked otherwise,
  no capability that lets a client publish, call services or set parameters; URDF meshes served
  as read-only assets;
- ``bridge``: ``LiveView``: raw DDS subscriptions forwarded as CDR with their ros2msg schemas,
  plus the robot (``/robot_description``, ``/tf_static``, ``/tf`` from Pinocchio at every joint
  state, ros/robot_tf.py).
"""
