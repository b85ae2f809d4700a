# Parameters of reachable_space_node for a Universal Robots UR5 (example-robot-data's
# ur5_robot.urdf); every parameter not set here keeps its default (docs/NODE.md; config/panda.yaml
# lists them all).  ros2 launch reachable_space_ros reachable_space.launch.py robot:=ur5
/**:
  ros__parameters:
    robot:
      # with robot_state_publisher running: urdf_path: "" and use_robot_description: true
      urdf_path: package://example-robot-data/robots/ur_description/urdf/ur5_robot.urdf
    base_frame: ""                   # empty: the URDF root link (world)
    end_effector_frame: tool0        # the tool flange (also the default tip of this URDF)
    envelope_links: [forearm_link, wrist_2_link]   # links with collision meshes
    horizon: 0.15                    # [s]
    tolerance: 0.001                 # [m]
