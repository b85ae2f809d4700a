# Reachable-space polytope P_x of one robot frame (Skuric, Padois, Daney 2022, eq. 7 and 10):
# every position the frame's origin can reach after holding a constant joint torque for
# `horizon` seconds, under torque, velocity, position and environment-plane limits.
# It is given as a V-representation (vertices, triangles) and an H-representation
# (normals, offsets) of the same convex polytope, both in the base frame `header.frame_id`.

# Status codes.
uint8 STATUS_OK=0          # full-dimensional polytope, ICHM converged within `tolerance`
uint8 STATUS_DEGENERATE=1  # flat or lower-dimensional (e.g. at a singularity); volume 0, H-rep still valid
uint8 STATUS_EMPTY=2       # no reachable point satisfies the constraints (e.g. planes exclude all); no geometry
uint8 STATUS_FAILED=3      # computation failed (bad input, solver failure); no geometry, see status_message

# Kinds of reachable space.
uint8 KIND_FRAME=0         # the origin of one frame (e.g. the end effector)
uint8 KIND_LINK_SEGMENT=1  # envelope of a link given as a segment between two frames (eq. 11)
uint8 KIND_LINK_BOX=2      # envelope of a link given as a box, hull of its 8 vertices' polytopes (eq. 13)
uint8 KIND_ARM=3           # envelope of several links (hull of their envelopes)

# frame_id: the base frame every coordinate below is expressed in (with frame_prefix applied).
# stamp: the stamp of the joint state this polytope was computed from.
std_msgs/Header header

string frame                # robot frame (or link / envelope name) whose reachable space this is
uint8 kind                  # one of KIND_*
float64 horizon             # t_h [s]: time the constant torque is held
float64 tolerance           # ICHM accuracy delta [m]

geometry_msgs/Point current_position    # x at the state's time [m]
geometry_msgs/Point free_position       # position reached with tau = tau_d (no extra torque) [m]

# V-representation.
geometry_msgs/Point[] vertices          # [m]
uint32[] triangles                      # 3 vertex indices per face; counter-clockwise seen from outside (normal points out)

# H-representation: a point p is inside iff normals[i] . p <= offsets[i] for every i.
# Unit outward normals, one per facet (coplanar triangles merged). In the base frame.
geometry_msgs/Vector3[] normals
float64[] offsets                       # [m]

float64 volume                          # [m^3]; 0 when DEGENERATE, EMPTY or FAILED
float64 max_gap                         # certificate: largest LP support value minus facet offset [m]; <= tolerance when converged
uint32 lp_count                         # linear programs solved
float64 compute_time                    # wall time of the computation [s]

uint8 status                            # one of STATUS_*
string status_message                   # human-readable reason for a non-OK status; on OK/DEGENERATE
                                        # also notes: "not certified (...)" when ICHM ran out of budget,
                                        # input corrections ("no velocities ...: dq = 0", "clamped ...");
                                        # empty when OK with nothing to note
