# The default building: an apartment like the paper's test bed (UMAR, NEST, Empa, Dübendorf):
# two bedrooms of identical plan (bedroom_1 with an exterior side wall, bedroom_2 beside
# another unit), a living/kitchen area with large south-east windows, radiant ceiling panels
# on on/off valves, one heat meter for the unit. Floors and ceilings border the units below
# and above (boundary adjacent_unit). Light-weight timber construction.
#
# Constructions: timber-frame and timber-joist elements of Swiss new build, insulated to the
# limit U-values of SIA 380/1:2016 for elements against outdoor air (0.17 W/(m² K) opaque,
# 1.0 W/(m² K) windows). Layer properties (conductivity, density, specific heat) are the
# design values of ISO 10456:2007 and EN 12524 for the materials named. Per element
# (with ISO 6946 wall surface resistances): exterior wall U 0.15, party wall 0.31, partition
# 0.48, floor/ceiling to the neighbouring units 0.22 W/(m² K).
# Windows: triple glazing with low-e coatings, U_w 1.0 W/(m² K) (SIA 380/1 limit), glazing
# g 0.50 and direct solar transmittance 0.42 (typical EN 410 values of such glazing), frame
# 25 % of the window area. External venetian blinds, shading factor F_c 0.25 (DIN 4108-2:2013
# value for external louvres at 45°), closed in the warm season (48 h mean outdoor temperature above
# 18 °C, the cooling-mode threshold) while more than 150 W/m² fall on the window.
# Gains: 80 W per person, bedrooms occupied 22:00-07:00, living 18:00-22:00 (local time UTC+1),
# small continuous appliance loads; furniture 10 kJ/(m² K) of floor (the ISO 52016-1 default).
# Ceiling panels on 40 % of the ceiling: 12 kJ/(m² K) (metal and water), panel-to-room 8
# W/(m² K), water-to-panel 25 W/(m² K) (panel product data), design flows 0.05 kg/s
# (bedrooms) and 0.13 kg/s (living).
name: umar_like_apartment
latitude_deg: 45.0
longitude_deg: 8.0
altitude_m: 250.0
adjacent_unit_temperature_c: 21.0
ground_temperature_c: 10.0
ground_reflectance: 0.2
blinds_season_above_c: 18.0
weather_file: ''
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
constructions:
  exterior_wall:
    # Ventilated cladding (not modelled) | wood-fibre board 60 | mineral wool 200 between
    # studs (λ 0.040 with 15 % studs) | OSB 15 | gypsum fibreboard 15 (outside -> inside).
    layer_names: [wood_fibre_board, mineral_wool_and_studs, osb, gypsum_fibreboard]
    thickness_m: [0.06, 0.2, 0.015, 0.015]
    conductivity_w_mk: [0.046, 0.04, 0.13, 0.32]
    density_kg_m3: [230.0, 60.0, 650.0, 1150.0]
    specific_heat_j_kgk: [2100.0, 1200.0, 1700.0, 1100.0]
    outside_absorptance: 0.5
    inside_absorptance: 0.3
    outside_emissivity: 0.9
    inside_emissivity: 0.9
  party_wall:
    # Double-stud wall to the neighbouring unit: gypsum 2 x 12.5 | mineral wool 100 | gypsum 2 x 12.5.
    layer_names: [gypsum_board_a, mineral_wool, gypsum_board_b]
    thickness_m: [0.025, 0.1, 0.025]
    conductivity_w_mk: [0.25, 0.035, 0.25]
    density_kg_m3: [900.0, 30.0, 900.0]
    specific_heat_j_kgk: [1000.0, 1030.0, 1000.0]
    outside_absorptance: 0.3
    inside_absorptance: 0.3
    outside_emissivity: 0.9
    inside_emissivity: 0.9
  partition:
    # Stud partition: gypsum 2 x 12.5 | mineral wool 60 | gypsum 2 x 12.5.
    layer_names: [gypsum_board_a, mineral_wool, gypsum_board_b]
    thickness_m: [0.025, 0.06, 0.025]
    conductivity_w_mk: [0.25, 0.035, 0.25]
    density_kg_m3: [900.0, 30.0, 900.0]
    specific_heat_j_kgk: [1000.0, 1030.0, 1000.0]
    outside_absorptance: 0.3
    inside_absorptance: 0.3
    outside_emissivity: 0.9
    inside_emissivity: 0.9
  floor:
    # Timber-joist floor, from the unit below up: gypsum board 15 | mineral wool 120 between
    # joists | OSB 22 | impact-sound mineral wool 20 | gypsum-fibre dry screed 25 | oak parquet 10.
    layer_names: [gypsum_board, mineral_wool, osb, impact_sound_wool, dry_screed, parquet]
    thickness_m: [0.015, 0.12, 0.022, 0.02, 0.025, 0.01]
    conductivity_w_mk: [0.25, 0.035, 0.13, 0.035, 0.32, 0.18]
    density_kg_m3: [900.0, 30.0, 650.0, 100.0, 1150.0, 700.0]
    specific_heat_j_kgk: [1000.0, 1030.0, 1700.0, 1030.0, 1100.0, 1600.0]
    outside_absorptance: 0.3
    inside_absorptance: 0.5
    outside_emissivity: 0.9
    inside_emissivity: 0.9
  ceiling:
    # The floor of the unit above, seen from below (outside = above).
    layer_names: [parquet, dry_screed, impact_sound_wool, osb, mineral_wool, gypsum_board]
    thickness_m: [0.01, 0.025, 0.02, 0.022, 0.12, 0.015]
    conductivity_w_mk: [0.18, 0.32, 0.035, 0.13, 0.035, 0.25]
    density_kg_m3: [700.0, 1150.0, 100.0, 650.0, 30.0, 900.0]
    specific_heat_j_kgk: [1600.0, 1100.0, 1030.0, 1700.0, 1030.0, 1000.0]
    outside_absorptance: 0.5
    inside_absorptance: 0.3
    outside_emissivity: 0.9
    inside_emissivity: 0.9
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
      facade: {construction: exterior_wall, area_m2: 6.1, orientation_deg: 135.0, tilt_deg: 90.0, boundary: outside}
      side_wall: {construction: exterior_wall, area_m2: 11.2, orientation_deg: 45.0, tilt_deg: 90.0, boundary: outside}
      floor: {construction: floor, area_m2: 15.0, orientation_deg: 0.0, tilt_deg: 180.0, boundary: adjacent_unit}
      ceiling: {construction: ceiling, area_m2: 15.0, orientation_deg: 0.0, tilt_deg: 0.0, boundary: adjacent_unit}
    windows:
      south_east: {area_m2: 3.0, orientation_deg: 135.0, tilt_deg: 90.0, u_w_m2k: 1.0, shgc: 0.5, transmittance: 0.42, panes: 3, frame_fraction: 0.25, blind_factor: 0.25, blind_close_above_w_m2: 150.0}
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
      facade: {construction: exterior_wall, area_m2: 6.1, orientation_deg: 135.0, tilt_deg: 90.0, boundary: outside}
      party_wall: {construction: party_wall, area_m2: 11.2, orientation_deg: 225.0, tilt_deg: 90.0, boundary: adjacent_unit}
      floor: {construction: floor, area_m2: 15.0, orientation_deg: 0.0, tilt_deg: 180.0, boundary: adjacent_unit}
      ceiling: {construction: ceiling, area_m2: 15.0, orientation_deg: 0.0, tilt_deg: 0.0, boundary: adjacent_unit}
    windows:
      south_east: {area_m2: 3.0, orientation_deg: 135.0, tilt_deg: 90.0, u_w_m2k: 1.0, shgc: 0.5, transmittance: 0.42, panes: 3, frame_fraction: 0.25, blind_factor: 0.25, blind_close_above_w_m2: 150.0}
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
      facade: {construction: exterior_wall, area_m2: 8.8, orientation_deg: 135.0, tilt_deg: 90.0, boundary: outside}
      end_wall: {construction: exterior_wall, area_m2: 6.2, orientation_deg: 225.0, tilt_deg: 90.0, boundary: outside}
      floor: {construction: floor, area_m2: 40.0, orientation_deg: 0.0, tilt_deg: 180.0, boundary: adjacent_unit}
      ceiling: {construction: ceiling, area_m2: 40.0, orientation_deg: 0.0, tilt_deg: 0.0, boundary: adjacent_unit}
    windows:
      south_east: {area_m2: 12.0, orientation_deg: 135.0, tilt_deg: 90.0, u_w_m2k: 1.0, shgc: 0.5, transmittance: 0.42, panes: 3, frame_fraction: 0.25, blind_factor: 0.25, blind_close_above_w_m2: 150.0}
walls:
  bedroom_1_bedroom_2: {room_a: bedroom_1, room_b: bedroom_2, construction: partition, area_m2: 10.0}
  bedroom_1_living: {room_a: bedroom_1, room_b: living, construction: partition, area_m2: 12.0}
  bedroom_2_living: {room_a: bedroom_2, room_b: living, construction: partition, area_m2: 12.0}
supply:
  heating_curve_ambient_c: [-10.0, 15.0]
  heating_curve_supply_c: [38.0, 28.0]
  heating_curve_window_h: 3.0
  cooling_supply_c: 16.0
