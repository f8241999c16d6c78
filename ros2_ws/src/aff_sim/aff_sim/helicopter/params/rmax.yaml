# R-Max-class helicopter (docs/paper-notes.md §5.7, revised per §5.9). SI units, angles in rad.
# Tags: [spec] public or recalled data, [A] assumption, [D] derived. Not an identified model:
# it is engineered to be self-consistent (hover trim ~8.3 deg collective, ~8.7 kW).
name: rmax
body:
  mass: 80.0          # [kg] [A] between 64 kg empty and 94 kg MTOW [spec]
  ixx: 9.0            # [kg m^2] [A] I_yy/I_xx ~ 2 as for the identified R-50
  iyy: 18.0
  izz: 15.0
main_rotor:
  radius: 1.5575      # [m] [spec]
  blades: 2
  chord: 0.15         # [m] [A] sigma = 0.0613, C_T/sigma ~ 0.071 in hover
  omega: 89.0         # [rad/s] 850 rpm [A]
  lift_slope: 5.7     # [1/rad] [A]
  cd0: 0.015          # [A]
  twist: 0.0          # [rad] [A]
  ct_max: 0.0074      # [A] C_T/sigma ~ 0.12
  wake_factor: 1.0    # eta_w [A] (as in the §5.7 derivation)
  induced_power_factor: 1.15   # kappa_i [A] (as in the §5.7 power figure)
  hub_height: 0.55    # [m] above CG [A]
  hub_x: 0.0          # [m] CG under the hub [A]
  hub_stiffness: 1000.0        # K_beta [N m/rad] [A] L_b ~ 159, M_a ~ 80 1/s^2 (R-50: 166, 82.6)
  flap_time_constant: 0.20     # tau_e [s] [A] gamma_fb ~ 0.9
  lon_gain: 0.14      # A_lon [rad TPP per unit stick] [A] (R-50 direct gain 0.14)
  lat_gain: 0.14      # B_lat [rad TPP per unit stick] [A]
  speed_flap_gain: 0.2         # K_mu [A] (X-Cell value)
  rotation: cw        # seen from above [A]; tail thrust to the left
tail_rotor:
  radius: 0.2725      # [m] [spec]
  blades: 2
  chord: 0.08         # [m] [A] sigma_tr = 0.187
  gear_ratio: 5.0     # Omega_tr = 445 rad/s, tip speed 121 m/s [A]
  lift_slope: 5.0     # [1/rad] [A]
  cd0: 0.015          # [A]
  ct_max: 0.028       # [A] C_T/sigma ~ 0.15, twice the hover value
  wake_factor: 1.0
  induced_power_factor: 1.15
  arm: 1.80           # l_tr [m] 3.63 - R_mr - R_tr [spec]
  height: 0.15        # h_tr [m] [A]
  blockage: 1.0       # f_t: fin out of the tail-rotor disc [A]
fuselage:
  area_x: 0.5         # [m^2] [A] X-Cell values scaled ~4-5x
  area_y: 1.2
  area_z: 1.0
vertical_fin:
  area: 0.10          # [m^2] [A]
  lift_slope: 2.0     # [1/rad] [A]
  arm: 1.80           # [m] at the tail rotor [A]
  height: 0.10        # [m] [A]
  wash_fraction: 0.0  # [A] fin clear of the tail-rotor wash
horizontal_fin:
  area: 0.10          # [m^2] [A]
  lift_slope: 3.0     # [1/rad] [A]
  arm: 1.00           # [m] [A]
actuators:
  time_constant: 0.026         # [s] 2 zeta/omega_n of omega_n = 38 rad/s, zeta = 0.5 (§5.5)
  collective_min: -0.0349      # [rad] -2 deg (§5.5)
  collective_max: 0.2443       # [rad] +14 deg
  pedal_min: -0.1745           # [rad] -10 deg
  pedal_max: 0.4363            # [rad] +25 deg
  collective_rate: 0.28        # [rad/s] full travel in ~1 s
  cyclic_rate: 2.0             # [1/s] full travel in ~1 s
  pedal_rate: 0.61             # [rad/s] full travel in ~1 s
atmosphere:
  origin_altitude: 0.0         # [m MSL]
  temperature_offset: 0.0      # [K] ISA
