# State of the kinematics node's motion, published on cdpc/motion_status.
std_msgs/Header header
# One of: idle, moving, holding, aborted.
string state
# Human-readable detail: which phase of a pick-and-place runs, or why a motion was aborted.
string detail
# Progress of the running goal, 0..1 (1 when idle after a completed goal).
float64 progress
# Which request is running: "move_to", "pick_and_place", or "" when idle.
string goal
