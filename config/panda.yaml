# Parameters of reachable_space_node for a Franka Panda (docs/NODE.md lists every parameter).
# Load with:  --ros-args --params-file config/panda.yaml
# The wildcard section applies whatever the node's name and namespace (several robots).
# Write doubles with a decimal point (0.0, not 0): ROS 2 parameter files are typed.
/**:
  ros__parameters:
    robot:
      urdf_path: ""                  # empty: robot_description (if enabled) or the built-in Panda
      use_robot_description: false   # true: build the model from the robot_description topic
      locked_joints: []              # 'joint' or 'joint:value'; the fingers are off the chain
      effort_limits: []              # 'joint:value' overrides of the URDF [N m or N]
      velocity_limits: []            # 'joint:value' overrides of the URDF [rad/s or m/s]
    base_frame: ""                   # empty: URDF root link (panda_link0)
    end_effector_frame: panda_hand_tcp   # empty: the URDF chain's tip (the Panda: the same)
    envelope_links: []               # e.g. [panda_link3, panda_link5, panda_link7] for envelopes
    arm_envelope: false              # whole-arm envelope (kind ARM)
    arm_geometry: boxes              # its links when envelope_links is empty: boxes | segments

    horizon: 0.15                    # t_h [s]; accurate up to ~0.25 s (paper, section 4)
    model: linear                    # linear (the paper's) | nonlinear (inner) | outer (guaranteed outer bound)
    nonlinear_preset: default        # model nonlinear's settings: default | accurate | fast
    tolerance: 0.001                 # ICHM delta [m]
    backend: native                  # C simplex
    time_limit: 0.25                 # [s] per polytope (then uncertified, see max_gap); 0: none
    rate: 0.0                        # [Hz]; 0: on every new joint state (newest only)
    joint_limit_margin: 0.02         # clamp joints this close beyond their limits [rad, rad/s]

    payload:
      mass: 0.0                      # [kg]
      com: [0.0, 0.0, 0.0]           # [m] in panda_hand_tcp
      inertia: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]   # ixx ixy ixz iyy iyz izz [kg m^2] about the com

    # 4 numbers per plane a, b, c, d:  a*x + b*y + c*z <= d  (base frame)
    # e.g. "stay above a table at z = 0.05":  [0.0, 0.0, -1.0, -0.05]
    planes: []
    # obstacles, one string each (base frame): "box cx cy cz sx sy sz [qx qy qz qw]",
    # "sphere cx cy cz r", "cylinder cx cy cz r length [qx qy qz qw]", "points x y z ..."
    obstacles: []
    obstacle_margin: 0.0             # [m] the obstacle planes keep from the obstacles
    plane_method: auto               # clip | lp | auto (clip above 200 planes)

    cube:
      publish: false                 # the constant-limit baseline C_x as a marker
      max_velocity: 1.7              # [m/s]  Panda datasheet
      max_acceleration: 13.0         # [m/s^2] Panda datasheet

    markers:
      mesh_color: [0.1, 0.5, 1.0, 0.35]
      envelope_color: [1.0, 0.55, 0.1, 0.25]
      edge_color: [0.05, 0.15, 0.45, 0.9]
      cube_color: [0.9, 0.2, 0.2, 0.15]
      text_color: [1.0, 1.0, 1.0, 1.0]
      edge_width: 0.002
      show_vertices: false
      vertex_size: 0.006
      show_volume: true
      text_size: 0.025

    frame_prefix: ""                 # e.g. "robot1/" (as robot_state_publisher)
    publish:
      polytope: true                 # reachable_space/polytope  (ReachablePolytope, end effector)
      polytopes: true                # reachable_space/polytopes (ReachablePolytopeArray, all)
      markers: true                  # reachable_space/markers   (MarkerArray)
      diagnostics: true              # /diagnostics
    diagnostics_period: 1.0          # [s]
    warning_throttle: 5.0            # [s] between identical log warnings
