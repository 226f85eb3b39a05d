rosbag2_bagfile_information:
  version: 9
  storage_identifier: mcap
  duration:
    nanoseconds: 86340000000000
  starting_time:
    nanoseconds_since_epoch: 1736467200000000000
  message_count: 11761
  topics_with_message_count:
  - topic_metadata:
      name: /clock
      type: rosgraph_msgs/msg/Clock
      serialization_format: cdr
      offered_qos_profiles:
      - history: keep_last
        depth: 1
        reliability: best_effort
        durability: volatile
        deadline:
          sec: 9223372036
          nsec: 854775807
        lifespan:
          sec: 9223372036
          nsec: 854775807
        liveliness: automatic
        liveliness_lease_duration:
          sec: 9223372036
          nsec: 854775807
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_692f7a66e93a3c83e71765d033b60349ba68023a8c689a79e48078bcb5c58564
    message_count: 1440
  - topic_metadata:
      name: /control/duty_cycles
      type: buildmpc_ros/msg/DutyCycles
      serialization_format: cdr
      offered_qos_profiles:
      - history: keep_last
        depth: 10
        reliability: reliable
        durability: volatile
        deadline: &id001
          sec: 9223372036
          nsec: 854775807
        lifespan: &id002
          sec: 9223372036
          nsec: 854775807
        liveliness: automatic
        liveliness_lease_duration: &id003
          sec: 9223372036
          nsec: 854775807
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_a3df29a00d1624627d1ed34972be5473e0db390e0ac15135cf70ed920916c20c
    message_count: 48
  - topic_metadata:
      name: /diagnostics
      type: diagnostic_msgs/msg/DiagnosticArray
      serialization_format: cdr
      offered_qos_profiles:
      - history: keep_last
        depth: 10
        reliability: reliable
        durability: volatile
        deadline: *id001
        lifespan: *id002
        liveliness: automatic
        liveliness_lease_duration: *id003
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_5a8a36efb05fb25070fa0fb3810290c0e6cd4862b54a8fb975a1ee8dc55a333e
    message_count: 2
  - topic_metadata:
      name: /mpc/plan
      type: buildmpc_ros/msg/MpcPlan
      serialization_format: cdr
      offered_qos_profiles:
      - history: keep_last
        depth: 10
        reliability: reliable
        durability: volatile
        deadline: *id001
        lifespan: *id002
        liveliness: automatic
        liveliness_lease_duration: *id003
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_96f3332c97c8c775d88934baa65b79ff58c9c0158f91eebe631256a74156c7f6
    message_count: 48
  - topic_metadata:
      name: /plant/heat_meter
      type: buildmpc_ros/msg/HeatMeter
      serialization_format: cdr
      offered_qos_profiles:
      - history: keep_last
        depth: 10
        reliability: reliable
        durability: volatile
        deadline: *id001
        lifespan: *id002
        liveliness: automatic
        liveliness_lease_duration: *id003
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_d36419b87af776ba23992822ee052b5145080f7e211bcd162adfc95ed56a7b23
    message_count: 1440
  - topic_metadata:
      name: /plant/rooms/bedroom_1/temperature
      type: sensor_msgs/msg/Temperature
      serialization_format: cdr
      offered_qos_profiles:
      - history: keep_last
        depth: 10
        reliability: reliable
        durability: volatile
        deadline: *id001
        lifespan: *id002
        liveliness: automatic
        liveliness_lease_duration: *id003
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_72514a14126ab9f8a9abec974c78e5610a367b59db5da355ff1fb982d5bad4b8
    message_count: 1440
  - topic_metadata:
      name: /plant/rooms/bedroom_2/temperature
      type: sensor_msgs/msg/Temperature
      serialization_format: cdr
      offered_qos_profiles:
      - history: keep_last
        depth: 10
        reliability: reliable
        durability: volatile
        deadline: *id001
        lifespan: *id002
        liveliness: automatic
        liveliness_lease_duration: *id003
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_72514a14126ab9f8a9abec974c78e5610a367b59db5da355ff1fb982d5bad4b8
    message_count: 1440
  - topic_metadata:
      name: /plant/rooms/living/temperature
      type: sensor_msgs/msg/Temperature
      serialization_format: cdr
      offered_qos_profiles:
      - history: keep_last
        depth: 10
        reliability: reliable
        durability: volatile
        deadline: *id001
        lifespan: *id002
        liveliness: automatic
        liveliness_lease_duration: *id003
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_72514a14126ab9f8a9abec974c78e5610a367b59db5da355ff1fb982d5bad4b8
    message_count: 1440
  - topic_metadata:
      name: /plant/valves/state
      type: buildmpc_ros/msg/ValveStates
      serialization_format: cdr
      offered_qos_profiles:
      - history: keep_last
        depth: 10
        reliability: reliable
        durability: volatile
        deadline: *id001
        lifespan: *id002
        liveliness: automatic
        liveliness_lease_duration: *id003
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_6ee3939a3b0c40f3781ada82a22ee84602eab2d1474f0d681704f54b3d9b1aa8
    message_count: 1440
  - topic_metadata:
      name: /plant/weather
      type: buildmpc_ros/msg/WeatherObservation
      serialization_format: cdr
      offered_qos_profiles:
      - history: keep_last
        depth: 10
        reliability: reliable
        durability: volatile
        deadline: *id001
        lifespan: *id002
        liveliness: automatic
        liveliness_lease_duration: *id003
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_29dca31df226e95a719662f99b6072ffa321aeb243f504e525fb1dc66eca61bf
    message_count: 1440
  - topic_metadata:
      name: /rooms/energy
      type: buildmpc_ros/msg/RoomEnergy
      serialization_format: cdr
      offered_qos_profiles:
      - history: keep_last
        depth: 10
        reliability: reliable
        durability: volatile
        deadline: *id001
        lifespan: *id002
        liveliness: automatic
        liveliness_lease_duration: *id003
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_eb5255856d1542766efa6723200191bf59f9f1867da0d5d4d368ba296bbd1eda
    message_count: 47
  - topic_metadata:
      name: /rooms/state
      type: buildmpc_ros/msg/RoomStates
      serialization_format: cdr
      offered_qos_profiles:
      - history: keep_last
        depth: 10
        reliability: reliable
        durability: volatile
        deadline: *id001
        lifespan: *id002
        liveliness: automatic
        liveliness_lease_duration: *id003
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_c085bd2c79354c9cb132beb25721ff1279d095c40d124d7e24f2a6e50724dc2a
    message_count: 48
  - topic_metadata:
      name: /valves/command
      type: buildmpc_ros/msg/ValveStates
      serialization_format: cdr
      offered_qos_profiles:
      - history: keep_last
        depth: 10
        reliability: reliable
        durability: volatile
        deadline: *id001
        lifespan: *id002
        liveliness: automatic
        liveliness_lease_duration: *id003
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_6ee3939a3b0c40f3781ada82a22ee84602eab2d1474f0d681704f54b3d9b1aa8
    message_count: 1440
  - topic_metadata:
      name: /weather/forecast
      type: buildmpc_ros/msg/WeatherForecast
      serialization_format: cdr
      offered_qos_profiles:
      - history: keep_last
        depth: 10
        reliability: reliable
        durability: volatile
        deadline: *id001
        lifespan: *id002
        liveliness: automatic
        liveliness_lease_duration: *id003
        avoid_ros_namespace_conventions: false
      type_description_hash: RIHS01_c36a31120591897b089449bc439be3eddd514da010c110843eb079443fefef9f
    message_count: 48
  compression_format: ''
  compression_mode: ''
  relative_file_paths:
  - sample_mpc_armax_1d_0.mcap
  files:
  - path: sample_mpc_armax_1d_0.mcap
    starting_time:
      nanoseconds_since_epoch: 1736467200000000000
    duration:
      nanoseconds: 86340000000000
    message_count: 11761
  custom_data: {}
  ros_distro: kilted
