# Where a motion goes: a joint configuration, a pose of a link, or a named (taught) point.
string JOINT=joint
string POSE=pose
string NAMED=named
string type
string[] joint_names              # JOINT: the joints of positions (empty: all, in the arm's order)
float64[] positions               # JOINT: rad
geometry_msgs/PoseStamped pose    # POSE: frame_id empty or base_link
string link                       # POSE: the link brought to the pose (empty: the planner's tip)
bool position_only                # POSE: ignore the orientation (always so for arms of fewer than 6 joints)
string name                       # NAMED: a taught point
