# Valve duty cycles for one control step, from a controller (hysteresis or MPC) to valve_driver.

std_msgs/Header header     # stamp: start of the control step the duty cycles apply to
string[] room_names        # room identifiers; entry i of the arrays below belongs to room i
float64[] duty             # fraction of the step each valve is open, 0..1
float64 period_s           # length of the control step, s
string controller          # name of the controller that computed the duty cycles
bool fallback              # true if a safe fallback law produced them
