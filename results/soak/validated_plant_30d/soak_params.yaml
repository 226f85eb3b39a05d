/**:
  ros__parameters:
    building:
      name: umar_like_apartment
      latitude_deg: 45.0
      longitude_deg: 8.0
      altitude_m: 250.0
      adjacent_unit_temperature_c: 21.0
      mode_policy: auto
      mode_heating_below_c: 14.0
      mode_cooling_above_c: 18.0
      mode_running_mean_h: 48.0
      sensor_noise_k: 0.05
      sensor_quantisation_k: 0.1
      meter_noise_fraction: 0.02
      raw_step_s: 60.0
      schedule_utc_offset_h: 1.0
      internal_gain_variation: 0.0
      internal_gain_seed: 0
      ground_temperature_c: 10.0
      ground_reflectance: 0.2
      blinds_season_above_c: 18.0
      weather_file: ''
      rooms:
        bedroom_1:
          floor_area_m2: 15.0
          ceiling_height_m: 2.6
          infiltration_ach: 0.4
          furniture_capacity_j_m2k: 10000.0
          panel_capacity_j_k: 72000.0
          panel_room_conductance_w_k: 48.0
          panel_air_fraction: 0.3
          panel_water_ua_w_k: 150.0
          design_mass_flow_kg_s: 0.05
          occupants: 1
          occupant_gain_w: 80.0
          occupied_from_h: 22.0
          occupied_to_h: 7.0
          appliance_gain_w: 10.0
          internal_air_fraction: 0.5
          solar_air_fraction: 0.1
          surfaces:
            ceiling:
              construction: ceiling
              area_m2: 15.0
              orientation_deg: 0.0
              tilt_deg: 0.0
              boundary: adjacent_unit
            facade:
              construction: exterior_wall
              area_m2: 6.1
              orientation_deg: 135.0
              tilt_deg: 90.0
              boundary: outside
            floor:
              construction: floor
              area_m2: 15.0
              orientation_deg: 0.0
              tilt_deg: 180.0
              boundary: adjacent_unit
            side_wall:
              construction: exterior_wall
              area_m2: 11.2
              orientation_deg: 45.0
              tilt_deg: 90.0
              boundary: outside
          windows:
            south_east:
              area_m2: 3.0
              orientation_deg: 135.0
              tilt_deg: 90.0
              u_w_m2k: 1.0
              shgc: 0.5
              transmittance: 0.42
              panes: 3
              frame_fraction: 0.25
              blind_factor: 0.25
              blind_close_above_w_m2: 150.0
        bedroom_2:
          floor_area_m2: 15.0
          ceiling_height_m: 2.6
          infiltration_ach: 0.4
          furniture_capacity_j_m2k: 10000.0
          panel_capacity_j_k: 72000.0
          panel_room_conductance_w_k: 48.0
          panel_air_fraction: 0.3
          panel_water_ua_w_k: 150.0
          design_mass_flow_kg_s: 0.05
          occupants: 1
          occupant_gain_w: 80.0
          occupied_from_h: 22.0
          occupied_to_h: 7.0
          appliance_gain_w: 10.0
          internal_air_fraction: 0.5
          solar_air_fraction: 0.1
          surfaces:
            ceiling:
              construction: ceiling
              area_m2: 15.0
              orientation_deg: 0.0
              tilt_deg: 0.0
              boundary: adjacent_unit
            facade:
              construction: exterior_wall
              area_m2: 6.1
              orientation_deg: 135.0
              tilt_deg: 90.0
              boundary: outside
            floor:
              construction: floor
              area_m2: 15.0
              orientation_deg: 0.0
              tilt_deg: 180.0
              boundary: adjacent_unit
            party_wall:
              construction: party_wall
              area_m2: 11.2
              orientation_deg: 225.0
              tilt_deg: 90.0
              boundary: adjacent_unit
          windows:
            south_east:
              area_m2: 3.0
              orientation_deg: 135.0
              tilt_deg: 90.0
              u_w_m2k: 1.0
              shgc: 0.5
              transmittance: 0.42
              panes: 3
              frame_fraction: 0.25
              blind_factor: 0.25
              blind_close_above_w_m2: 150.0
        living:
          floor_area_m2: 40.0
          ceiling_height_m: 2.6
          infiltration_ach: 0.4
          furniture_capacity_j_m2k: 10000.0
          panel_capacity_j_k: 192000.0
          panel_room_conductance_w_k: 128.0
          panel_air_fraction: 0.3
          panel_water_ua_w_k: 400.0
          design_mass_flow_kg_s: 0.13
          occupants: 2
          occupant_gain_w: 80.0
          occupied_from_h: 18.0
          occupied_to_h: 22.0
          appliance_gain_w: 60.0
          internal_air_fraction: 0.5
          solar_air_fraction: 0.1
          surfaces:
            ceiling:
              construction: ceiling
              area_m2: 40.0
              orientation_deg: 0.0
              tilt_deg: 0.0
              boundary: adjacent_unit
            end_wall:
              construction: exterior_wall
              area_m2: 6.2
              orientation_deg: 225.0
              tilt_deg: 90.0
              boundary: outside
            facade:
              construction: exterior_wall
              area_m2: 8.8
              orientation_deg: 135.0
              tilt_deg: 90.0
              boundary: outside
            floor:
              construction: floor
              area_m2: 40.0
              orientation_deg: 0.0
              tilt_deg: 180.0
              boundary: adjacent_unit
          windows:
            south_east:
              area_m2: 12.0
              orientation_deg: 135.0
              tilt_deg: 90.0
              u_w_m2k: 1.0
              shgc: 0.5
              transmittance: 0.42
              panes: 3
              frame_fraction: 0.25
              blind_factor: 0.25
              blind_close_above_w_m2: 150.0
      walls:
        bedroom_1_bedroom_2:
          room_a: bedroom_1
          room_b: bedroom_2
          construction: partition
          area_m2: 10.0
        bedroom_1_living:
          room_a: bedroom_1
          room_b: living
          construction: partition
          area_m2: 12.0
        bedroom_2_living:
          room_a: bedroom_2
          room_b: living
          construction: partition
          area_m2: 12.0
      supply:
        heating_curve_ambient_c:
        - -10.0
        - 15.0
        heating_curve_supply_c:
        - 38.0
        - 28.0
        heating_curve_window_h: 3.0
        cooling_supply_c: 16.0
      constructions:
        ceiling:
          layer_names:
          - parquet
          - dry_screed
          - impact_sound_wool
          - osb
          - mineral_wool
          - gypsum_board
          thickness_m:
          - 0.01
          - 0.025
          - 0.02
          - 0.022
          - 0.12
          - 0.015
          conductivity_w_mk:
          - 0.18
          - 0.32
          - 0.035
          - 0.13
          - 0.035
          - 0.25
          density_kg_m3:
          - 700.0
          - 1150.0
          - 100.0
          - 650.0
          - 30.0
          - 900.0
          specific_heat_j_kgk:
          - 1600.0
          - 1100.0
          - 1030.0
          - 1700.0
          - 1030.0
          - 1000.0
          outside_absorptance: 0.5
          inside_absorptance: 0.3
          outside_emissivity: 0.9
          inside_emissivity: 0.9
        exterior_wall:
          layer_names:
          - wood_fibre_board
          - mineral_wool_and_studs
          - osb
          - gypsum_fibreboard
          thickness_m:
          - 0.06
          - 0.2
          - 0.015
          - 0.015
          conductivity_w_mk:
          - 0.046
          - 0.04
          - 0.13
          - 0.32
          density_kg_m3:
          - 230.0
          - 60.0
          - 650.0
          - 1150.0
          specific_heat_j_kgk:
          - 2100.0
          - 1200.0
          - 1700.0
          - 1100.0
          outside_absorptance: 0.5
          inside_absorptance: 0.3
          outside_emissivity: 0.9
          inside_emissivity: 0.9
        floor:
          layer_names:
          - gypsum_board
          - mineral_wool
          - osb
          - impact_sound_wool
          - dry_screed
          - parquet
          thickness_m:
          - 0.015
          - 0.12
          - 0.022
          - 0.02
          - 0.025
          - 0.01
          conductivity_w_mk:
          - 0.25
          - 0.035
          - 0.13
          - 0.035
          - 0.32
          - 0.18
          density_kg_m3:
          - 900.0
          - 30.0
          - 650.0
          - 100.0
          - 1150.0
          - 700.0
          specific_heat_j_kgk:
          - 1000.0
          - 1030.0
          - 1700.0
          - 1030.0
          - 1100.0
          - 1600.0
          outside_absorptance: 0.3
          inside_absorptance: 0.5
          outside_emissivity: 0.9
          inside_emissivity: 0.9
        partition:
          layer_names:
          - gypsum_board_a
          - mineral_wool
          - gypsum_board_b
          thickness_m:
          - 0.025
          - 0.06
          - 0.025
          conductivity_w_mk:
          - 0.25
          - 0.035
          - 0.25
          density_kg_m3:
          - 900.0
          - 30.0
          - 900.0
          specific_heat_j_kgk:
          - 1000.0
          - 1030.0
          - 1000.0
          outside_absorptance: 0.3
          inside_absorptance: 0.3
          outside_emissivity: 0.9
          inside_emissivity: 0.9
        party_wall:
          layer_names:
          - gypsum_board_a
          - mineral_wool
          - gypsum_board_b
          thickness_m:
          - 0.025
          - 0.1
          - 0.025
          conductivity_w_mk:
          - 0.25
          - 0.035
          - 0.25
          density_kg_m3:
          - 900.0
          - 30.0
          - 900.0
          specific_heat_j_kgk:
          - 1000.0
          - 1030.0
          - 1000.0
          outside_absorptance: 0.3
          inside_absorptance: 0.3
          outside_emissivity: 0.9
          inside_emissivity: 0.9
    control:
      step_s: 1800.0
      horizon_steps: 12
    comfort:
      timezone: Europe/Rome
      heating:
        start_hour:
        - 8.0
        - 22.0
        lower_c:
        - 20.0
        - 21.0
        upper_c:
        - 25.0
        - 24.0
      cooling:
        start_hour:
        - 8.0
        - 22.0
        lower_c:
        - 21.0
        - 21.0
        upper_c:
        - 27.0
        - 25.0
    setpoint:
      heating_c: 22.0
      cooling_c: 24.0
plant_simulator:
  ros__parameters:
    plant:
      start_time: '2025-01-01'
      duration_days: 30.0
      seed: 0
      time_mode: sim
      command_timeout_s: 20.0
      startup_wait_s: 60.0
      exit_when_finished: true
      wall_rate: 1.0
    faults:
      scenario_file: ''
    use_sim_time: false
sensor_node:
  ros__parameters:
    sensor:
      min_c: -10.0
      max_c: 50.0
      stale_after_s: 600.0
      freeze_after_s: 21600.0
      completion_timeout_s: 0.5
    use_sim_time: true
forecast_node:
  ros__parameters:
    forecast:
      weather_file: ''
      error:
        model: none
        ambient_sigma_k: 0.5
        ghi_sigma_fraction: 0.1
        seed: 0
    faults:
      scenario_file: ''
      run_start: ''
    use_sim_time: true
valve_driver:
  ros__parameters:
    pwm:
      min_on_s: 0.0
      min_off_s: 0.0
      tick_source: plant
      duty_timeout_s: 15.0
    use_sim_time: true
hysteresis_controller:
  ros__parameters:
    hysteresis:
      band_k: 1.0
      setpoint_source: occupant
      mode: auto
mpc_node:
  ros__parameters:
    mpc:
      model_file: bags/models/armax_apartment_year.npz
      input_weight: 1.0
      slack_weight: 100.0
      time_limit_s: 10.0
      max_input_age_s: 600.0
      input_timeout_s: 2.0
    faults:
      scenario_file: ''
      run_start: ''
    use_sim_time: true
bag_recorder:
  ros__parameters:
    recorder:
      output: results/tmp/soak_30d
      log_time: header
      chunk_size_bytes: 1048576
      compression: zstd
      overwrite: false
      flush_every_s: 5.0
    use_sim_time: true
bag_player:
  ros__parameters:
    player:
      bag: ''
      rate: 1.0
      start_offset_s: 0.0
      duration_s: 0.0
      loop: false
      clock: true
energy_estimator:
  ros__parameters:
    use_sim_time: true
