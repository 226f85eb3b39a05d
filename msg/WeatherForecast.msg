# Weather forecast over the control horizon, published by forecast_node at each control step.
# Sample k covers [start + k*step_s, start + (k+1)*step_s) and holds the mean over that period.

std_msgs/Header header                     # stamp: time the forecast was issued
builtin_interfaces/Time start              # start of the first forecast period
float64 step_s                             # length of each forecast period, s
float64[] ambient_temperature_c            # mean ambient temperature per period, degC
float64[] global_horizontal_irradiance_w_m2  # mean global horizontal irradiance per period, W/m^2
string source                              # where the forecast comes from (file, model, service)
string error_model                         # "none", "gaussian", "persistence", ...
