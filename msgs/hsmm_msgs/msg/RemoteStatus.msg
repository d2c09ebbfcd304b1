# What remote_node is doing. Published on /remote/status at a fixed rate and on every
# mode change.

# No model and no link: the arm holds still.
uint8 MODE_WAITING=0
# Heartbeat alive: the arm tracks the operator's (mirrored) command.
uint8 MODE_TELEOP=1
# Heartbeat timed out with a valid model: the arm finishes the task on its own.
uint8 MODE_AUTONOMOUS=2
# Heartbeat timed out without a model, or an autonomous motion finished: hold.
uint8 MODE_HOLD=3

builtin_interfaces/Time stamp
uint8 mode

# The model in use; empty model_id and revision 0 when there is none.
string model_id
uint64 revision

# The HSMM state the arm is tracking, -1 when none.
int32 current_state

# Seconds since the last heartbeat was received (node's monotonic clock); -1 if never.
float64 since_heartbeat

# The goal the remote believes the operator was heading for: an end state of the model
# (end_probabilities > 0 in HsmmModel; every terminal state is one), -1: unknown.
# Its probability, and whether it was set explicitly (/remote/goal) rather than inferred.
# Explicit: set on /remote/goal or by the operator's intent (its heartbeat).
int32 goal_state
float64 goal_probability
bool goal_explicit

# Why the node is in its mode, empty in waiting and teleop: where the goal of an
# autonomous motion comes from, or why it holds ("goal uncertain (5: 0.52, 9: 0.41):
# waiting at branch state 3", "link lost and no model: holding", ...).
string reason
