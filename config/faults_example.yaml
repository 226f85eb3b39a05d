# A fault scenario the nodes play (buildmpc run --faults config/faults_example.yaml, or the
# parameter faults.scenario_file of plant_simulator, forecast_node and mpc_node). Each fault:
# kind, start (hours after the run start, or an ISO 8601 date-time), duration_h, room for the
# faults of one sensor, and the kind's parameters. Kinds and what each node does:
# buildmpc_ros/core/faults/.
faults:
  - {kind: valve_link_lost, start: 3, duration_h: 2}
  - {kind: sensor_nan, start: 6, duration_h: 2, room: living}
  - {kind: sensor_drift, start: 10, duration_h: 4, room: bedroom_2, rate_k_per_h: 0.5}
  - {kind: meter_stopped, start: 16, duration_h: 1.5}
  - {kind: forecast_stopped, start: 20, duration_h: 1.5}
  - {kind: blinds_opened, start: 32, duration_h: 3, factor: 3}
  - {kind: solver_time_limit, start: 38, duration_h: 1}
