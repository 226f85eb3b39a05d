# Weather measured at the site (the plant's weather station), published every raw step.

std_msgs/Header header
float64 ambient_temperature_c           # dry-bulb ambient temperature, degC
float64 global_horizontal_irradiance_w_m2  # global horizontal irradiance, W/m^2
