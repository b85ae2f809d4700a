# Parameters of reachable_space_node for a UFactory xArm7 (example-robot-data's xarm7.urdf);
# every parameter not set here keeps its default (docs/NODE.md; config/panda.yaml lists them all).
#   ros2 launch reachable_space_ros reachable_space.launch.py robot:=xarm7
/**:
  ros__parameters:
    robot:
      # with robot_state_publisher running: urdf_path: "" and use_robot_description: true
      urdf_path: package://example-robot-data/robots/xarm_description/urdf/xarm7.urdf
    base_frame: ""                   # empty: the URDF root link (world)
    end_effector_frame: link_eef     # the end-effector flange (also the default tip)
    envelope_links: [link3, link5]   # links with collision meshes
    horizon: 0.15                    # [s]
    tolerance: 0.001                 # [m]
