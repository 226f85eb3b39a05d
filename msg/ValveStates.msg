# On/off valve states (on the plant's state topic) or commands (on the valve command topic),
# one entry per room. Arrays are parallel with room_names.

std_msgs/Header header   # stamp: time from which the states hold
string[] room_names        # room identifiers; entry i of the arrays below belongs to room i
bool[] open              # true: valve open (design mass flow), false: closed
