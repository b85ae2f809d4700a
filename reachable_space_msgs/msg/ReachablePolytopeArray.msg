# All reachable-space polytopes computed from one joint state (end effector, links, arm envelope).
# header: frame_id = base frame; stamp = the stamp of the joint state they were computed from.
std_msgs/Header header
ReachablePolytope[] polytopes
