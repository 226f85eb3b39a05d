# The unit's heat meter: total thermal power and energy delivered by the hydronic loop.
# Positive power heats the rooms, negative power cools them.

uint8 MODE_OFF = 0
uint8 MODE_HEATING = 1
uint8 MODE_COOLING = 2

std_msgs/Header header             # stamp: end of the measurement period
float64 thermal_power_w            # mean thermal power over the period, W (signed)
float64 period_s                   # measurement period, s
float64 heating_energy_j           # meter register: cumulative heating energy, J
float64 cooling_energy_j           # meter register: cumulative cooling energy (positive), J
float64 supply_temperature_c       # supply water temperature, degC
float64 return_temperature_c       # return water temperature, degC
float64 mass_flow_kg_s             # total water mass flow, kg/s
uint8 mode                         # MODE_* of the hydronic system
bool valid                         # false while the meter reports no valid value
