# Realistic sensor suite (DESIGN 6): the SITL's default. Every key is required except the DVL
# altitude pair; unknown keys are refused. Rates in Hz, noise as 1 sigma per axis unless a key
# says density. Scenarios change figures here (e.g. usbl.enabled) or name another file.
ideal: false                          # true: every sensor exact on every call (see ideal.yaml)
environment:                          # physical constants the sensors see (DESIGN 2)
  water_density_kgm3: 1025.0          # rho in p = p_atm + rho g z
  gravity_mps2: 9.81                  # g, in the specific force and the pressure
  atmospheric_pressure_pa: 101325.0   # p_atm at the surface
  water_temperature_c: 15.0           # reported with the pressure (no noise)
  magnetic_field_ned_gauss: [0.2, 0.0, 0.4]   # Earth field north, east, down (G; 1 G = 100 uT)
imu:
  rate_hz: 200.0                      # the SITL overrides it with the control rate
  gyro:
    noise_density_radps_rthz: 3.4e-4  # white noise density, rad/s/sqrt(Hz)
    turn_on_bias_sigma_radps: 5.0e-4  # 1 sigma of the bias at start, rad/s (per axis)
    bias_walk_radps_rts: 2.0e-5       # bias random walk, rad/s per sqrt(s)
  accel:
    noise_density_mps2_rthz: 4.0e-3   # white noise density, m/s^2/sqrt(Hz)
    turn_on_bias_sigma_mps2: 0.01     # 1 sigma of the bias at start, m/s^2 (per axis)
    bias_walk_mps2_rts: 3.0e-4        # bias random walk, m/s^2 per sqrt(s)
  mag:
    rate_hz: 50.0                     # fills ImuSample.mag_gauss at most once per IMU sample
    noise_gauss: 0.01                 # 1 uT, per axis
    bias_gauss: [0.0, 0.0, 0.0]       # residual hard-iron offset after calibration, G
depth:                                # MS5837-30BA class, via absolute pressure
  rate_hz: 50.0
  noise_pa: 20.0                      # 0.2 mbar, about 2 mm of water
  bias_pa: 0.0                        # constant offset, Pa
gps:
  enabled: true
  rate_hz: 5.0
  sigma_m: 0.5                        # on north and on east
  surface_depth_m: 0.3                # fix only while depth < this (antenna near the surface)
  at_depth: false                     # true: a fix at any depth (the paper assumes one)
usbl:                                 # acoustic position fix, at any depth
  enabled: false                      # scenarios turn it on
  rate_hz: 5.0
  sigma_m: 0.05                       # on north and on east
dvl:
  bottom_track:                       # body velocity over ground, nu[0:3]
    enabled: true
    rate_hz: 10.0
    sigma_mps: 0.02                   # per axis
    max_altitude_m: null              # with seabed_depth_m: no bottom lock above this altitude
    seabed_depth_m: null              # flat seabed depth, m; null with max_altitude_m: always lock
    altitude_sigma_m: 0.05            # the range to that seabed (DISTANCE_SENSOR), 1 sigma, m
  water_track:                        # body velocity through the water, nu_r[0:3]
    enabled: true
    rate_hz: 5.0
    sigma_mps: 0.03                   # per axis
