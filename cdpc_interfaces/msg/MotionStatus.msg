# State of the kinematics node's motion, published latched on cdpc/motion_status.
string IDLE="idle"           # no motion; holding the last pose
string WAITING="waiting"     # no measured winch angles yet, or the motor bridge does not follow
string MOVING="moving"       # a goal (action or service) is being carried out
string STOPPING="stopping"   # a cancelled goal: a jerk-limited stop where the payload is
string ABORTED="aborted"     # the last motion was aborted (detail says why); holding
std_msgs/Header header
# One of the constants above.
string state
# The phase of the running goal (a pick-and-place's segment label), or why a motion was aborted.
string detail
# Progress of the running goal, 0..1 (1 when idle after a completed goal).
float64 progress
# Which goal is running: "move_to", "pick_and_place", or "" when none.
string goal
