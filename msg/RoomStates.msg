# Room temperatures per control step, one entry per room, as published by sensor_node.
# Arrays are parallel: entry i of every array belongs to room_names[i].

uint8 QUALITY_OK = 0            # valid, fresh, in range
uint8 QUALITY_STALE = 1         # no fresh reading within the staleness limit; last good value held
uint8 QUALITY_OUT_OF_RANGE = 2  # readings outside the plausible range were dropped
uint8 QUALITY_INVALID = 3       # readings were NaN or infinite and were dropped
uint8 QUALITY_MISSING = 4       # no reading ever received; temperature_c is NaN
uint8 QUALITY_FROZEN = 5        # the reading has not changed for longer than the freeze limit

std_msgs/Header header          # stamp: end of the averaging period (the control sample instant)
string[] room_names        # room identifiers; entry i of the arrays below belongs to room i
float64[] temperature_c         # mean room temperature over the period, degC
float64[] last_temperature_c    # last valid raw reading in the period, degC
uint8[] quality                 # QUALITY_* per room
uint32[] sample_count           # raw readings averaged per room
float64 period_s                # averaging period (the control step), s
