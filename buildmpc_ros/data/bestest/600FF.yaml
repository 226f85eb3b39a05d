# ANSI/ASHRAE Standard 140-2020 (BESTEST), case 600FF: case 600 free-floating (no
# thermostat). Inputs from NREL BESTEST-GSR (see SOURCE.md); what the source does not give
# and the method chosen: CASES.md.
case:
  name: '600FF'
  thermostat: none
  heating_below_c: 20.0
  cooling_above_c: 27.0
  weather_file: 725650TYCST.epw
building:
  name: bestest_600ff
  latitude_deg: 39.83
  longitude_deg: -104.65
  altitude_m: 1650.0
  mode_policy: heating
  ground_reflectance: 0.2
  sensor_noise_k: 0.0
  sensor_quantisation_k: 0.0
  meter_noise_fraction: 0.0
  constructions:
    LTWALL:
      layer_names: [wood_siding, fiberglass_quilt, plasterboard]
      thickness_m: [0.009, 0.066, 0.012]
      conductivity_w_mk: [0.14, 0.04, 0.16]
      density_kg_m3: [530.0, 12.0, 950.0]
      specific_heat_j_kgk: [900.0, 840.0, 840.0]
      outside_absorptance: 0.6
      inside_absorptance: 0.6
      outside_emissivity: 0.9
      inside_emissivity: 0.9
    LTROOF:
      layer_names: [roof_deck, fiberglass_quilt, plasterboard]
      thickness_m: [0.019, 0.1118, 0.010]
      conductivity_w_mk: [0.14, 0.04, 0.16]
      density_kg_m3: [530.0, 12.0, 950.0]
      specific_heat_j_kgk: [900.0, 840.0, 840.0]
      outside_absorptance: 0.6
      inside_absorptance: 0.6
      outside_emissivity: 0.9
      inside_emissivity: 0.9
    LTFLOOR:
      # The insulation is a no-mass layer of R = 25.075 m² K/W (thickness R x k).
      layer_names: [insulation_no_mass, timber_flooring]
      thickness_m: [1.003, 0.025]
      conductivity_w_mk: [0.04, 0.14]
      density_kg_m3: [0.0, 650.0]
      specific_heat_j_kgk: [0.0, 1200.0]
      # The floor's outer face gets no sun (EnergyPlus NoSun).
      outside_absorptance: 0.0
      inside_absorptance: 0.6
      outside_emissivity: 0.9
      inside_emissivity: 0.9
  rooms:
    zone:
      floor_area_m2: 48.0
      ceiling_height_m: 2.7
      infiltration_ach: 0.5
      furniture_capacity_j_m2k: 0.0
      # No ceiling panel in BESTEST: a small, uncoupled node (the valve never opens).
      panel_capacity_j_k: 1000.0
      panel_room_conductance_w_k: 0.0
      panel_water_ua_w_k: 1.0
      design_mass_flow_kg_s: 0.01
      occupants: 0
      appliance_gain_w: 200.0
      internal_air_fraction: 0.4
      solar_air_fraction: 0.0
      surfaces:
        north_wall: {construction: LTWALL, area_m2: 21.6, orientation_deg: 0.0, tilt_deg: 90.0, boundary: outside}
        east_wall: {construction: LTWALL, area_m2: 16.2, orientation_deg: 90.0, tilt_deg: 90.0, boundary: outside}
        south_wall: {construction: LTWALL, area_m2: 9.6, orientation_deg: 180.0, tilt_deg: 90.0, boundary: outside}
        west_wall: {construction: LTWALL, area_m2: 16.2, orientation_deg: 270.0, tilt_deg: 90.0, boundary: outside}
        roof: {construction: LTROOF, area_m2: 48.0, orientation_deg: 180.0, tilt_deg: 0.0, boundary: outside}
        floor: {construction: LTFLOOR, area_m2: 48.0, orientation_deg: 180.0, tilt_deg: 180.0, boundary: outside}
      windows:
        south:
          # Two 3 x 2 m windows, no frame. Double clear glazing of 2 x 3.048 mm panes:
          # normal-incidence system transmittance 0.70 and SHGC 0.76, centre-of-glass U 2.9
          # W/(m² K) with ISO 6946 surface resistances, computed from the pane data (CASES.md).
          area_m2: 12.0
          orientation_deg: 180.0
          tilt_deg: 90.0
          u_w_m2k: 2.9
          shgc: 0.76
          transmittance: 0.70
          panes: 2
          frame_fraction: 0.0
