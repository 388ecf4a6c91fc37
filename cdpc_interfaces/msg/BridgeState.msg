# State of the motor bridge, published latched on cdpc/bridge_state when it changes and every 0.5 s.
# The kinematics node sends its planned motions (motor_bridge/play_trajectory) while it is READY.
uint8 UNCONFIGURED=0   # no bus open (lifecycle unconfigured or finalized)
uint8 INACTIVE=1       # drives configured and disabled (lifecycle inactive)
uint8 READY=2          # drives enabled and holding: a trajectory or a command stream that starts there
uint8 FOLLOWING=3      # drives enabled and following cdpc/motor_commands
uint8 HALTED=4         # a command was refused or motor_bridge/halt: holding; motor_bridge/enable
uint8 STOPPED=5        # quick stop (fault, emergency stop, bus error, lost drive): motor_bridge/recover
uint8 BUSY=6           # a lifecycle transition or a recovery is running
uint8 PLAYING=7        # drives enabled and playing a trajectory (motor_bridge/play_trajectory)
std_msgs/Header header
uint8 state
# Why the bridge is in this state, in words (empty while following or playing).
string reason
# Following, but no command arrived for command_timeout: the drives stopped and hold.
bool watchdog
