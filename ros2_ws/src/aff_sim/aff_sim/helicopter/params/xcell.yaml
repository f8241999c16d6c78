# Gavrilets' X-Cell 60 SE (Handbook of UAVs 2015, ch. 15, Table 15.1; docs/paper-notes.md §5.6, §5.9).
# SI units, angles in rad. Cyclic is normalised stick [-1, 1]: one unit is Gavrilets' full
# cyclic (0.096 rad) times A_lon = B_lat = 4.2 rad/rad, i.e. 0.4032 rad of TPP tilt.
name: xcell
body:
  mass: 8.2
  ixx: 0.18
  iyy: 0.34
  izz: 0.28
main_rotor:
  radius: 0.775
  blades: 2
  chord: 0.058
  omega: 167.0        # [rad/s] 1600 rpm
  lift_slope: 5.5
  cd0: 0.024
  twist: 0.0
  ct_max: 0.0055
  wake_factor: 0.9    # eta_w (Table 15.1)
  induced_power_factor: 1.0
  hub_height: 0.235
  hub_x: 0.0
  hub_stiffness: 54.0
  flap_time_constant: 0.1198   # 16/(gamma_fb Omega), gamma_fb = 0.8
  lon_gain: 0.4032    # 4.2 rad/rad x 0.096 rad per unit
  lat_gain: 0.4032
  speed_flap_gain: 0.2
  rotation: cw
tail_rotor:
  radius: 0.13
  blades: 2
  chord: 0.029
  gear_ratio: 4.66
  lift_slope: 5.0
  cd0: 0.024
  ct_max: 0.05
  wake_factor: 0.9
  induced_power_factor: 1.0
  arm: 0.91
  height: 0.08
  blockage: 0.8305    # 1 - 3/4 S_vf/(pi R_tr^2)
fuselage:
  area_x: 0.10
  area_y: 0.22
  area_z: 0.15
vertical_fin:
  area: 0.012
  lift_slope: 2.0
  arm: 0.91           # Gavrilets applies the fin force at the tail-rotor station
  height: 0.08
  wash_fraction: 0.2  # epsilon (Table 15.1)
horizontal_fin:
  area: 0.01
  lift_slope: 3.0
  arm: 0.71
actuators:
  time_constant: 0.028         # 2 zeta/omega_n of omega_n = 36 rad/s, zeta = 0.5
  collective_min: -0.183       # delta_col,max = 0.183 rad
  collective_max: 0.183
  pedal_min: -0.28             # 0.1 rad trim offset -/+ delta_r,max = 0.38 rad
  pedal_max: 0.48
  collective_rate: 2.0         # [rad/s] [A] hobby servos, ~0.1 s per 60 deg
  cyclic_rate: 10.0            # [1/s] [A]
  pedal_rate: 4.0              # [rad/s] [A]
atmosphere:
  origin_altitude: 0.0
  temperature_offset: 0.0
