# Parameters of reachable_space_node for a Kinova Jaco2 j2s6s200 (example-robot-data's
# kinova.urdf: three continuous joints, controlled without position limits; the two-finger
# gripper is fixed in this URDF); every parameter not set here keeps its default (docs/NODE.md;
# config/panda.yaml lists them all).
#   ros2 launch reachable_space_ros reachable_space.launch.py robot:=kinova
/**:
  ros__parameters:
    robot:
      # with robot_state_publisher running: urdf_path: "" and use_robot_description: true
      urdf_path: package://example-robot-data/robots/kinova_description/robots/kinova.urdf
    base_frame: ""                           # empty: the URDF root link (base)
    end_effector_frame: j2s6s200_end_effector   # also the default tip of this URDF
    envelope_links: [j2s6s200_link_3, j2s6s200_link_5]   # links with collision meshes
    horizon: 0.15                            # [s]
    tolerance: 0.001                         # [m]
