# The autopilot's MAVLink parameters (autopilot/core/parameters.py: build_parameters), besides
# the gains, whose defaults come from the active gain set (config/gains/) and whose limits are
# below. DESIGN 3: ArduSub's name where ArduSub has the setting (names and values checked
# against ArduSub/Parameters.cpp, AC_WPNav.cpp and AC_Fence.cpp), our own prefix otherwise.
# Each setting: type (INT32 or REAL32), default, min, max (a write outside is refused and the
# current value echoed), description, optional units, values (INT32: the allowed ones) and
# reboot_required (read at start only). The order here is the order of the parameter table.
settings:
  SYSID_THISMAV:
    type: INT32
    default: 1
    min: 1
    max: 255
    description: MAVLink system id of this vehicle (ArduSub 4.5's name; ArduPilot master renames it MAV_SYSID)
    reboot_required: true
  SYSID_MYGCS:
    type: INT32
    default: 255       # ArduSub 4.5's default: QGroundControl's and MAVProxy's system id
    min: 1
    max: 255
    description: "System id of the ground station in command (ArduSub 4.5's name; master renames it MAV_GCS_SYSID): only its HEARTBEAT and MANUAL_CONTROL feed the GCS failsafe and the pilot input, and with SYSID_ENFORCE only it commands"
  SYSID_ENFORCE:
    type: INT32
    default: 0         # ArduSub 4.5's default: commands from every system id are taken
    min: 0
    max: 1
    values: [0, 1]
    description: "1: commands, parameter and mission writes, MANUAL_CONTROL, SET_POSITION_TARGET_* and stream-rate changes only from SYSID_MYGCS; others still get telemetry and can read parameters and the mission (autopilot/mavlink/gcs_filter.py)"
  FRAME_CONFIG:
    type: INT32
    default: 1
    min: 0
    max: 7
    values: [1, 7]
    description: "Thruster frame, ArduSub's numbering: 1 Vectored (config/frames/vectored6), 7 Custom (config/frames/direct4, the paper's ideal actuation)"
    reboot_required: true
  ARMING_CHECK:
    type: INT32
    default: 1         # ArduPilot's default, 1: every pre-arm check (AP_Arming.cpp)
    min: 1
    max: 1
    values: [1]
    description: "Pre-arm checks: always 1, all of them (autopilot/core/vehicle.py arming_checks); a forced arm (COMMAND_LONG ARM_DISARM param2 21196) skips them. Ground stations read it: MAVProxy warns \"Arming checks disabled\" at each arming unless it is 1"
  MOT_1_DIRECTION:
    type: INT32
    default: 1
    min: -1
    max: 1
    values: [-1, 1]
    description: "Thruster 1 (frame order, 1-based as ArduSub) direction: 1 normal, -1 reversed (ArduSub's motor reversal, QGC's Motors page)"
  MOT_2_DIRECTION:
    type: INT32
    default: 1
    min: -1
    max: 1
    values: [-1, 1]
    description: "Thruster 2 (frame order, 1-based as ArduSub) direction: 1 normal, -1 reversed (ArduSub's motor reversal, QGC's Motors page)"
  MOT_3_DIRECTION:
    type: INT32
    default: 1
    min: -1
    max: 1
    values: [-1, 1]
    description: "Thruster 3 (frame order, 1-based as ArduSub) direction: 1 normal, -1 reversed (ArduSub's motor reversal, QGC's Motors page)"
  MOT_4_DIRECTION:
    type: INT32
    default: 1
    min: -1
    max: 1
    values: [-1, 1]
    description: "Thruster 4 (frame order, 1-based as ArduSub) direction: 1 normal, -1 reversed (ArduSub's motor reversal, QGC's Motors page)"
  MOT_5_DIRECTION:
    type: INT32
    default: 1
    min: -1
    max: 1
    values: [-1, 1]
    description: "Thruster 5 (frame order, 1-based as ArduSub) direction: 1 normal, -1 reversed (ArduSub's motor reversal, QGC's Motors page)"
  MOT_6_DIRECTION:
    type: INT32
    default: 1
    min: -1
    max: 1
    values: [-1, 1]
    description: "Thruster 6 (frame order, 1-based as ArduSub) direction: 1 normal, -1 reversed (ArduSub's motor reversal, QGC's Motors page)"
  MOT_7_DIRECTION:
    type: INT32
    default: 1
    min: -1
    max: 1
    values: [-1, 1]
    description: "Thruster 7 (frame order, 1-based as ArduSub) direction: 1 normal, -1 reversed (ArduSub's motor reversal, QGC's Motors page)"
  MOT_8_DIRECTION:
    type: INT32
    default: 1
    min: -1
    max: 1
    values: [-1, 1]
    description: "Thruster 8 (frame order, 1-based as ArduSub) direction: 1 normal, -1 reversed (ArduSub's motor reversal, QGC's Motors page)"
  CTRL_TYPE:
    type: INT32
    default: 2
    min: 0
    max: 3
    description: "Controller: 0 SMC, 1 DSMC, 2 OSMC (DSMC + current observer), 3 PID (cascaded baseline)"
  FS_GCS_ENABLE:
    type: INT32
    default: 2         # ArduSub's default (FS_GCS_DISARM); a positively buoyant ROV then rises
    min: 0
    max: 4
    description: "Action on loss of the GCS heartbeat (ArduSub values): 0 Disabled, 1 Warn only, 2 Disarm, 3 Depth hold, 4 Surface"
  FS_GCS_TIMEOUT:
    type: REAL32
    default: 5.0       # ArduSub's FS_GCS_TIMEOUT_S
    min: 1.0
    max: 120.0
    units: s
    description: Time without a GCS heartbeat before the GCS failsafe triggers
  FS_LEAK_ENABLE:
    type: INT32
    default: 1         # ArduSub's default (warn only)
    min: 0
    max: 2
    description: "Action on a leak (ArduSub values): 0 Disabled, 1 Warn only, 2 Enter surface mode"
  FS_PILOT_INPUT:
    type: INT32
    default: 2         # ArduSub's default (FS_PILOT_INPUT_DISARM, ArduSub/Parameters.cpp)
    min: 0
    max: 2
    description: "Action on loss of pilot input (MANUAL_CONTROL): 0 Disabled, 1 Warn only, 2 Disarm"
  FS_PILOT_TIMEOUT:
    type: REAL32
    default: 3.0       # ArduSub's default
    min: 0.1
    max: 3.0
    units: s
    description: Time without MANUAL_CONTROL before the pilot input failsafe triggers (and the sticks count as centred)
  RC_OVERRIDE_TIME:
    type: REAL32
    default: 3.0       # ArduPilot's default (libraries/RC_Channel/RC_Channels_VarInfo.h)
    min: -1.0
    max: 120.0
    units: s
    description: "Time after which an RC override channel (RC_CHANNELS_OVERRIDE, and the sticks of MANUAL_CONTROL) reverts to neutral; 0 disables overrides, -1 never times out"
  FS_TEMP_ENABLE:
    type: INT32
    default: 0         # ArduSub's default (disabled)
    min: 0
    max: 1
    description: "Internal temperature failsafe: 0 Disabled, 1 Warn only"
  FS_TEMP_MAX:
    type: REAL32
    default: 62.0      # ArduSub's default
    min: 0.0
    max: 100.0
    units: degC
    description: Internal temperature above which (for 2 s) the temperature failsafe triggers
  FS_PRESS_ENABLE:
    type: INT32
    default: 0         # ArduSub's default (disabled)
    min: 0
    max: 1
    description: "Internal pressure failsafe: 0 Disabled, 1 Warn only"
  FS_PRESS_MAX:
    type: REAL32
    default: 105000.0  # ArduSub's default
    min: 0.0
    max: 200000.0
    units: Pa
    description: Internal pressure above which (for 2 s) the pressure failsafe triggers
  FS_EKF_ACTION:
    type: INT32
    default: 0         # ArduSub's default (disabled)
    min: 0
    max: 2
    description: "Action when the EKF's velocity or compass innovation test ratio stays above FS_EKF_THRESH for 2 s: 0 Disabled, 1 Warn only, 2 Disarm"
  FS_EKF_THRESH:
    type: REAL32
    default: 0.8       # ArduSub's default
    min: 0.1
    max: 2.0
    description: "EKF failsafe threshold on the innovation test ratio (1.0: at the innovation gate): 0.6 Strict, 0.8 Default, 1.0 Relaxed"
  FS_CRASH_CHECK:
    type: INT32
    default: 0         # ArduSub's default (disabled)
    min: 0
    max: 2
    description: "Action when the heading error stays over 30 deg for 2 s in a controlled mode: 0 Disabled, 1 Warn only, 2 Disarm"
  # The battery failsafe (issue 11; AP_BattMonitor's names, autopilot/core/battery.py), on the
  # power module's BATTERY_STATUS. 0 disables a threshold, as in ArduPilot.
  BATT_CAPACITY:
    type: REAL32
    default: 18000.0   # this vehicle's 18 Ah pack (sitl/battery.py; ArduPilot's default 3300)
    min: 0.0
    max: 1000000.0
    units: mAh
    description: Capacity of the battery when full
  BATT_LOW_VOLT:
    type: REAL32
    default: 10.5      # ArduPilot's default
    min: 0.0
    max: 100.0
    units: V
    description: Voltage below which (for BATT_LOW_TIMER) the low battery failsafe triggers; 0 disabled
  BATT_CRT_VOLT:
    type: REAL32
    default: 0.0
    min: 0.0
    max: 100.0
    units: V
    description: Voltage below which (for BATT_LOW_TIMER) the critical battery failsafe triggers; 0 disabled
  BATT_LOW_MAH:
    type: REAL32
    default: 0.0
    min: 0.0
    max: 1000000.0
    units: mAh
    description: Remaining capacity below which the low battery failsafe triggers; 0 disabled
  BATT_CRT_MAH:
    type: REAL32
    default: 0.0
    min: 0.0
    max: 1000000.0
    units: mAh
    description: Remaining capacity below which the critical battery failsafe triggers; 0 disabled
  BATT_LOW_TIMER:
    type: REAL32
    default: 10.0      # ArduPilot's default
    min: 0.0
    max: 120.0
    units: s
    description: Time the voltage stays below a threshold before its failsafe triggers
  BATT_FS_LOW_ACT:
    type: INT32
    default: 0
    min: 0
    max: 3
    description: "Low battery failsafe action (ArduSub values): 0 None, 1 Warn, 2 Disarm, 3 Enter surface mode"
  BATT_FS_CRT_ACT:
    type: INT32
    default: 0
    min: 0
    max: 3
    description: "Critical battery failsafe action (ArduSub values): 0 None, 1 Warn, 2 Disarm, 3 Enter surface mode"
  WPNAV_SPEED:
    type: REAL32
    default: 50.0      # the mission planner's 0.5 m/s (guidance/mission.py PlanSettings)
    min: 10.0
    max: 200.0         # ArduSub allows 2000; Lingrui's thrust ends near 2 m/s
    units: cm/s
    description: Horizontal speed along the mission's Dubins path
  WPNAV_ACCEL:
    type: REAL32
    default: 20.0      # 0.2 m/s^2; below ArduSub's 50..500 range, hence our own range
    min: 5.0
    max: 200.0
    units: cm/s/s
    description: Horizontal acceleration to and from the mission speed
  WPNAV_SPEED_UP:
    type: REAL32
    default: 30.0
    min: 10.0
    max: 150.0
    units: cm/s
    description: Ascent rate during a mission and when surfacing
  WPNAV_SPEED_DN:
    type: REAL32
    default: 30.0
    min: 10.0
    max: 150.0
    units: cm/s
    description: Descent rate during a mission
  WP_RADIUS_M:
    type: REAL32
    default: 1.0
    min: 0.1
    max: 50.0
    units: m
    description: Minimum turn radius of the Dubins path between waypoints (not a waypoint acceptance radius)
  FENCE_ALT_MIN:
    type: REAL32
    default: -100.0    # Lingrui's operating depth (DESIGN 5); ArduSub's -100 m floor
    min: -100.0
    max: 0.0
    units: m
    description: Depth limit as an altitude (ArduSub's sign, -depth); always enforced here, no FENCE_ENABLE
  JS_GAIN_DEFAULT:
    type: REAL32
    default: 0.5       # ArduSub's default (ArduSub/Parameters.cpp)
    min: 0.1
    max: 1.0
    description: "Pilot gain at boot, within [JS_GAIN_MIN, JS_GAIN_MAX]: full stick is this share of full thrust (ArduSub); the current gain is NAMED_VALUE_FLOAT PilotGain"
  JS_GAIN_MAX:
    type: REAL32
    default: 1.0       # ArduSub's default
    min: 0.2
    max: 1.0
    description: Maximum pilot gain (gain_inc stops here)
  JS_GAIN_MIN:
    type: REAL32
    default: 0.25      # ArduSub's default
    min: 0.1
    max: 0.8
    description: Minimum pilot gain (gain_dec stops here)
  JS_GAIN_STEPS:
    type: INT32
    default: 4         # ArduSub's default
    min: 1
    max: 10
    description: "Steps between JS_GAIN_MIN and JS_GAIN_MAX for the gain_inc / gain_dec buttons; 1: always JS_GAIN_DEFAULT"
  JS_THR_GAIN:
    type: REAL32
    default: 1.0       # ArduSub's default
    min: 0.5
    max: 4.0
    description: Scalar on the pilot gain for the throttle (heave) stick (ArduSub)
  BTN0_FUNCTION:
    type: INT32
    default: 0
    min: 0
    max: 111
    values: &btn_functions [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 21, 22, 23, 24, 25, 26, 27, 31, 32, 33, 34, 35, 36, 41, 42, 43, 44, 45, 46, 47, 48, 49, 51, 52, 53, 54, 55, 56, 57, 58, 59, 61, 62, 63, 64, 65, 66, 67, 68, 69, 70, 71, 72, 73, 74, 75, 76, 77, 78, 79, 80, 81, 82, 83, 84, 85, 86, 87, 91, 92, 93, 94, 95, 96, 101, 102, 103, 104, 105, 106, 107, 108, 109, 110, 111]
    description: "Function of joystick button 0 (AP_JSButton numbers; ArduSub's default table)"
  BTN0_SFUNCTION:
    type: INT32
    default: 0
    min: 0
    max: 111
    values: *btn_functions
    description: "Function with shift held of joystick button 0 (AP_JSButton numbers; ArduSub's default table)"
  BTN1_FUNCTION:
    type: INT32
    default: 5
    min: 0
    max: 111
    values: *btn_functions
    description: "Function of joystick button 1 (AP_JSButton numbers; ArduSub's default table)"
  BTN1_SFUNCTION:
    type: INT32
    default: 0
    min: 0
    max: 111
    values: *btn_functions
    description: "Function with shift held of joystick button 1 (AP_JSButton numbers; ArduSub's default table)"
  BTN2_FUNCTION:
    type: INT32
    default: 7
    min: 0
    max: 111
    values: *btn_functions
    description: "Function of joystick button 2 (AP_JSButton numbers; ArduSub's default table)"
  BTN2_SFUNCTION:
    type: INT32
    default: 0
    min: 0
    max: 111
    values: *btn_functions
    description: "Function with shift held of joystick button 2 (AP_JSButton numbers; ArduSub's default table)"
  BTN3_FUNCTION:
    type: INT32
    default: 6
    min: 0
    max: 111
    values: *btn_functions
    description: "Function of joystick button 3 (AP_JSButton numbers; ArduSub's default table)"
  BTN3_SFUNCTION:
    type: INT32
    default: 0
    min: 0
    max: 111
    values: *btn_functions
    description: "Function with shift held of joystick button 3 (AP_JSButton numbers; ArduSub's default table)"
  BTN4_FUNCTION:
    type: INT32
    default: 4
    min: 0
    max: 111
    values: *btn_functions
    description: "Function of joystick button 4 (AP_JSButton numbers; ArduSub's default table)"
  BTN4_SFUNCTION:
    type: INT32
    default: 0
    min: 0
    max: 111
    values: *btn_functions
    description: "Function with shift held of joystick button 4 (AP_JSButton numbers; ArduSub's default table)"
  BTN5_FUNCTION:
    type: INT32
    default: 1
    min: 0
    max: 111
    values: *btn_functions
    description: "Function of joystick button 5 (AP_JSButton numbers; ArduSub's default table)"
  BTN5_SFUNCTION:
    type: INT32
    default: 0
    min: 0
    max: 111
    values: *btn_functions
    description: "Function with shift held of joystick button 5 (AP_JSButton numbers; ArduSub's default table)"
  BTN6_FUNCTION:
    type: INT32
    default: 3
    min: 0
    max: 111
    values: *btn_functions
    description: "Function of joystick button 6 (AP_JSButton numbers; ArduSub's default table)"
  BTN6_SFUNCTION:
    type: INT32
    default: 0
    min: 0
    max: 111
    values: *btn_functions
    description: "Function with shift held of joystick button 6 (AP_JSButton numbers; ArduSub's default table)"
  BTN7_FUNCTION:
    type: INT32
    default: 21
    min: 0
    max: 111
    values: *btn_functions
    description: "Function of joystick button 7 (AP_JSButton numbers; ArduSub's default table)"
  BTN7_SFUNCTION:
    type: INT32
    default: 0
    min: 0
    max: 111
    values: *btn_functions
    description: "Function with shift held of joystick button 7 (AP_JSButton numbers; ArduSub's default table)"
  BTN8_FUNCTION:
    type: INT32
    default: 48
    min: 0
    max: 111
    values: *btn_functions
    description: "Function of joystick button 8 (AP_JSButton numbers; ArduSub's default table)"
  BTN8_SFUNCTION:
    type: INT32
    default: 0
    min: 0
    max: 111
    values: *btn_functions
    description: "Function with shift held of joystick button 8 (AP_JSButton numbers; ArduSub's default table)"
  BTN9_FUNCTION:
    type: INT32
    default: 23
    min: 0
    max: 111
    values: *btn_functions
    description: "Function of joystick button 9 (AP_JSButton numbers; ArduSub's default table)"
  BTN9_SFUNCTION:
    type: INT32
    default: 27
    min: 0
    max: 111
    values: *btn_functions
    description: "Function with shift held of joystick button 9 (AP_JSButton numbers; ArduSub's default table)"
  BTN10_FUNCTION:
    type: INT32
    default: 22
    min: 0
    max: 111
    values: *btn_functions
    description: "Function of joystick button 10 (AP_JSButton numbers; ArduSub's default table)"
  BTN10_SFUNCTION:
    type: INT32
    default: 26
    min: 0
    max: 111
    values: *btn_functions
    description: "Function with shift held of joystick button 10 (AP_JSButton numbers; ArduSub's default table)"
  BTN11_FUNCTION:
    type: INT32
    default: 42
    min: 0
    max: 111
    values: *btn_functions
    description: "Function of joystick button 11 (AP_JSButton numbers; ArduSub's default table)"
  BTN11_SFUNCTION:
    type: INT32
    default: 47
    min: 0
    max: 111
    values: *btn_functions
    description: "Function with shift held of joystick button 11 (AP_JSButton numbers; ArduSub's default table)"
  BTN12_FUNCTION:
    type: INT32
    default: 43
    min: 0
    max: 111
    values: *btn_functions
    description: "Function of joystick button 12 (AP_JSButton numbers; ArduSub's default table)"
  BTN12_SFUNCTION:
    type: INT32
    default: 46
    min: 0
    max: 111
    values: *btn_functions
    description: "Function with shift held of joystick button 12 (AP_JSButton numbers; ArduSub's default table)"
  BTN13_FUNCTION:
    type: INT32
    default: 33
    min: 0
    max: 111
    values: *btn_functions
    description: "Function of joystick button 13 (AP_JSButton numbers; ArduSub's default table)"
  BTN13_SFUNCTION:
    type: INT32
    default: 45
    min: 0
    max: 111
    values: *btn_functions
    description: "Function with shift held of joystick button 13 (AP_JSButton numbers; ArduSub's default table)"
  BTN14_FUNCTION:
    type: INT32
    default: 32
    min: 0
    max: 111
    values: *btn_functions
    description: "Function of joystick button 14 (AP_JSButton numbers; ArduSub's default table)"
  BTN14_SFUNCTION:
    type: INT32
    default: 44
    min: 0
    max: 111
    values: *btn_functions
    description: "Function with shift held of joystick button 14 (AP_JSButton numbers; ArduSub's default table)"
  BTN15_FUNCTION:
    type: INT32
    default: 0
    min: 0
    max: 111
    values: *btn_functions
    description: "Function of joystick button 15 (AP_JSButton numbers; ArduSub's default table)"
  BTN15_SFUNCTION:
    type: INT32
    default: 0
    min: 0
    max: 111
    values: *btn_functions
    description: "Function with shift held of joystick button 15 (AP_JSButton numbers; ArduSub's default table)"
  BTN16_FUNCTION:
    type: INT32
    default: 0
    min: 0
    max: 111
    values: *btn_functions
    description: "Function of joystick button 16 (AP_JSButton numbers; ArduSub's default table)"
  BTN16_SFUNCTION:
    type: INT32
    default: 0
    min: 0
    max: 111
    values: *btn_functions
    description: "Function with shift held of joystick button 16 (AP_JSButton numbers; ArduSub's default table)"
  BTN17_FUNCTION:
    type: INT32
    default: 0
    min: 0
    max: 111
    values: *btn_functions
    description: "Function of joystick button 17 (AP_JSButton numbers; ArduSub's default table)"
  BTN17_SFUNCTION:
    type: INT32
    default: 0
    min: 0
    max: 111
    values: *btn_functions
    description: "Function with shift held of joystick button 17 (AP_JSButton numbers; ArduSub's default table)"
  BTN18_FUNCTION:
    type: INT32
    default: 0
    min: 0
    max: 111
    values: *btn_functions
    description: "Function of joystick button 18 (AP_JSButton numbers; ArduSub's default table)"
  BTN18_SFUNCTION:
    type: INT32
    default: 0
    min: 0
    max: 111
    values: *btn_functions
    description: "Function with shift held of joystick button 18 (AP_JSButton numbers; ArduSub's default table)"
  BTN19_FUNCTION:
    type: INT32
    default: 0
    min: 0
    max: 111
    values: *btn_functions
    description: "Function of joystick button 19 (AP_JSButton numbers; ArduSub's default table)"
  BTN19_SFUNCTION:
    type: INT32
    default: 0
    min: 0
    max: 111
    values: *btn_functions
    description: "Function with shift held of joystick button 19 (AP_JSButton numbers; ArduSub's default table)"
  BTN20_FUNCTION:
    type: INT32
    default: 0
    min: 0
    max: 111
    values: *btn_functions
    description: "Function of joystick button 20 (AP_JSButton numbers; ArduSub's default table)"
  BTN20_SFUNCTION:
    type: INT32
    default: 0
    min: 0
    max: 111
    values: *btn_functions
    description: "Function with shift held of joystick button 20 (AP_JSButton numbers; ArduSub's default table)"
  BTN21_FUNCTION:
    type: INT32
    default: 0
    min: 0
    max: 111
    values: *btn_functions
    description: "Function of joystick button 21 (AP_JSButton numbers; ArduSub's default table)"
  BTN21_SFUNCTION:
    type: INT32
    default: 0
    min: 0
    max: 111
    values: *btn_functions
    description: "Function with shift held of joystick button 21 (AP_JSButton numbers; ArduSub's default table)"
  BTN22_FUNCTION:
    type: INT32
    default: 0
    min: 0
    max: 111
    values: *btn_functions
    description: "Function of joystick button 22 (AP_JSButton numbers; ArduSub's default table)"
  BTN22_SFUNCTION:
    type: INT32
    default: 0
    min: 0
    max: 111
    values: *btn_functions
    description: "Function with shift held of joystick button 22 (AP_JSButton numbers; ArduSub's default table)"
  BTN23_FUNCTION:
    type: INT32
    default: 0
    min: 0
    max: 111
    values: *btn_functions
    description: "Function of joystick button 23 (AP_JSButton numbers; ArduSub's default table)"
  BTN23_SFUNCTION:
    type: INT32
    default: 0
    min: 0
    max: 111
    values: *btn_functions
    description: "Function with shift held of joystick button 23 (AP_JSButton numbers; ArduSub's default table)"
  BTN24_FUNCTION:
    type: INT32
    default: 0
    min: 0
    max: 111
    values: *btn_functions
    description: "Function of joystick button 24 (AP_JSButton numbers; ArduSub's default table)"
  BTN24_SFUNCTION:
    type: INT32
    default: 0
    min: 0
    max: 111
    values: *btn_functions
    description: "Function with shift held of joystick button 24 (AP_JSButton numbers; ArduSub's default table)"
  BTN25_FUNCTION:
    type: INT32
    default: 0
    min: 0
    max: 111
    values: *btn_functions
    description: "Function of joystick button 25 (AP_JSButton numbers; ArduSub's default table)"
  BTN25_SFUNCTION:
    type: INT32
    default: 0
    min: 0
    max: 111
    values: *btn_functions
    description: "Function with shift held of joystick button 25 (AP_JSButton numbers; ArduSub's default table)"
  BTN26_FUNCTION:
    type: INT32
    default: 0
    min: 0
    max: 111
    values: *btn_functions
    description: "Function of joystick button 26 (AP_JSButton numbers; ArduSub's default table)"
  BTN26_SFUNCTION:
    type: INT32
    default: 0
    min: 0
    max: 111
    values: *btn_functions
    description: "Function with shift held of joystick button 26 (AP_JSButton numbers; ArduSub's default table)"
  BTN27_FUNCTION:
    type: INT32
    default: 0
    min: 0
    max: 111
    values: *btn_functions
    description: "Function of joystick button 27 (AP_JSButton numbers; ArduSub's default table)"
  BTN27_SFUNCTION:
    type: INT32
    default: 0
    min: 0
    max: 111
    values: *btn_functions
    description: "Function with shift held of joystick button 27 (AP_JSButton numbers; ArduSub's default table)"
  BTN28_FUNCTION:
    type: INT32
    default: 0
    min: 0
    max: 111
    values: *btn_functions
    description: "Function of joystick button 28 (AP_JSButton numbers; ArduSub's default table)"
  BTN28_SFUNCTION:
    type: INT32
    default: 0
    min: 0
    max: 111
    values: *btn_functions
    description: "Function with shift held of joystick button 28 (AP_JSButton numbers; ArduSub's default table)"
  BTN29_FUNCTION:
    type: INT32
    default: 0
    min: 0
    max: 111
    values: *btn_functions
    description: "Function of joystick button 29 (AP_JSButton numbers; ArduSub's default table)"
  BTN29_SFUNCTION:
    type: INT32
    default: 0
    min: 0
    max: 111
    values: *btn_functions
    description: "Function with shift held of joystick button 29 (AP_JSButton numbers; ArduSub's default table)"
  BTN30_FUNCTION:
    type: INT32
    default: 0
    min: 0
    max: 111
    values: *btn_functions
    description: "Function of joystick button 30 (AP_JSButton numbers; ArduSub's default table)"
  BTN30_SFUNCTION:
    type: INT32
    default: 0
    min: 0
    max: 111
    values: *btn_functions
    description: "Function with shift held of joystick button 30 (AP_JSButton numbers; ArduSub's default table)"
  BTN31_FUNCTION:
    type: INT32
    default: 0
    min: 0
    max: 111
    values: *btn_functions
    description: "Function of joystick button 31 (AP_JSButton numbers; ArduSub's default table)"
  BTN31_SFUNCTION:
    type: INT32
    default: 0
    min: 0
    max: 111
    values: *btn_functions
    description: "Function with shift held of joystick button 31 (AP_JSButton numbers; ArduSub's default table)"
# Gains: [min, max] of each gain (every axis of a vector gain), its units and description. A
# gain that config/gains/ requires > 0 needs min > 0 here. Both shipped sets (paper, sitl) lie
# inside these ranges.
gain_limits:
  dsmc:                # OSMC_*: DSMC and OSMC share these (Eq. 20-31)
    K_eta: {min: 0.01, max: 100.0, units: 1/s, description: OSMC/DSMC outer sliding-surface slope K_eta}
    rho: {min: 0.001, max: 100.0, units: m/s, description: OSMC/DSMC outer switching gain rho}
    sigma: {min: 1.0e-4, max: 10.0, description: OSMC/DSMC outer boundary layer sigma}
    K_v: {min: 0.01, max: 100.0, units: 1/s, description: OSMC/DSMC inner sliding-surface slope K_v}
    Psi: {min: 0.001, max: 1000.0, description: OSMC/DSMC adaptive gain Psi of the unknown-dynamics estimate}
    Gamma: {min: 0.001, max: 10000.0, units: N, description: OSMC/DSMC inner switching gain Gamma (N m for yaw)}
    theta: {min: 1.0e-4, max: 10.0, description: OSMC/DSMC inner boundary layer theta}
  observer:
    alpha: {min: 0.01, max: 100.0, units: 1/s, description: Ocean-current observer rate alpha (Eq. 38)}
  smc:
    K: {min: 0.01, max: 100.0, units: 1/s, description: SMC sliding-surface slope K}
    rho: {min: 0.001, max: 100.0, units: m/s/s, description: SMC switching gain rho}
    sigma: {min: 1.0e-4, max: 10.0, description: SMC boundary layer sigma}
  pid:
    pos_P: {min: 0.01, max: 100.0, units: 1/s, description: PID position P gain}
    vel_P: {min: 0.01, max: 1000.0, units: 1/s, description: PID velocity P gain}
    vel_I: {min: 0.0, max: 1000.0, units: 1/s/s, description: PID velocity I gain}
    vel_D: {min: 0.0, max: 100.0, description: PID velocity D gain}
    vel_IMAX: {min: 0.0, max: 100.0, units: m/s/s, description: PID velocity integrator bound}
