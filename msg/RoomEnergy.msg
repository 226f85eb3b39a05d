# Per-room thermal energy estimated by energy_estimator over one control step from the heat
# meter and the valve states: Q_i = Q_total * m_i b_i / sum_j m_j b_j.

std_msgs/Header header            # stamp: end of the control step
builtin_interfaces/Time period_start  # start of the control step
float64 period_s                  # metered time within the step, s (shorter if samples are missing)
string[] room_names        # room identifiers; entry i of the arrays below belongs to room i
float64[] energy_j                # energy delivered to the room over the step, J (signed)
float64[] mean_power_w            # energy_j / period_s, W
float64[] valve_duty              # realised valve open fraction over the step, 0..1
float64 supply_temperature_c      # mean supply temperature over the step, degC
uint8 mode                        # HeatMeter.MODE_* that held during the step
float64 metered_energy_j          # total metered energy over the step, J (signed)
float64 unallocated_energy_j      # metered energy while every valve was closed, J
bool valid                        # false if meter or valve data were missing for the step
