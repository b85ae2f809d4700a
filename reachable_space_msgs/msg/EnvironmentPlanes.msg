# Environment constraints A_e x <= b_e (Skuric et al. 2022, eq. 8) as planes.
# The allowed side of plane i is  coef[0]*x + coef[1]*y + coef[2]*z + coef[3] <= 0,
# i.e. (coef[0], coef[1], coef[2]) points out of the allowed region (towards the obstacle).
# The normal need not be unit length; a zero or non-finite normal rejects that plane.
# Example: "stay above the table z >= 0.5"  ->  coef = [0, 0, -1, 0.5].
#
# header.frame_id: the frame the planes are expressed in; must be the node's base frame, with or
# without its frame_prefix (empty = base frame); planes in any other frame are ignored (warning).
# Note: the node's static `planes` parameter uses 4 numbers a, b, c, d meaning a x + b y + c z <= d,
# i.e. coef = [a, b, c, -d] here.
# A new message replaces the previous set of dynamic planes; an empty list clears them.
std_msgs/Header header
shape_msgs/Plane[] planes
