<?xml version="1.0"?>
<!--
  modpilot's MAVLink dialect: MAVLink common.xml plus the companion's own messages.
  Message ids 45100-45199 are ours: none of common, ardupilotmega, or the other dialects
  that ship with pymavlink use them (checked by tests/mavlink_defs/test_dialect.py).
  Regenerate the Python module with:  python -m modpilot.mavlink_defs.generate
-->
<mavlink>
  <include>common.xml</include>
  <dialect>45</dialect>
  <enums>
    <enum name="MODPILOT_CUSTOM_MODE">
      <description>The HEARTBEAT custom_mode of the vehicle's aircraft: the flight mode in force (MANUAL, STABILISED: set with MAV_CMD_DO_SET_MODE or SET_MODE, base_mode MAV_MODE_FLAG_CUSTOM_MODE_ENABLED), the failsafe, or an onboard plan (the own-ship's mission, the target's script). The numbers are ArduPlane's for the nearest mode, because ground stations show a MAV_TYPE_FIXED_WING's custom_mode by ArduPlane's table (MAVProxy, and QGroundControl's ArduPilot support): 0 MANUAL, 2 STABILIZE, 5 FBWA, 10 AUTO.</description>
      <entry value="0" name="MODPILOT_CUSTOM_MODE_MANUAL"><description>Direct stick (the default): MANUAL_CONTROL x / y / r move the elevator, aileron and rudder, z the throttle (ArduPlane MANUAL).</description></entry>
      <entry value="2" name="MODPILOT_CUSTOM_MODE_FAILSAFE"><description>No MANUAL_CONTROL for FS_TIMEOUT: the failsafe holds wings level, pitch at trim, trim throttle; not selectable (shown as ArduPlane STABILIZE, which levels the wings hands off).</description></entry>
      <entry value="5" name="MODPILOT_CUSTOM_MODE_STABILISED"><description>Stabilised (ArduPlane FBWA, PX4 Stabilized): MANUAL_CONTROL y / x are roll / pitch angle targets within the aircraft's limits, z the throttle, r rudder added to the turn coordination; the vehicle's inner loops fly the surfaces.</description></entry>
      <entry value="10" name="MODPILOT_CUSTOM_MODE_AUTO"><description>An onboard plan flies the system (ArduPlane AUTO): the own-ship its uploaded mission (MAV_CMD_MISSION_START, or MAV_CMD_DO_SET_MODE / SET_MODE to AUTO with a plan stored; the companion flies each item with its modules through the stabilised inner loops, MANUAL_CONTROL as in STABILISED), the simulated target (sysid 2) its scenario's script, which nobody commands.</description></entry>
    </enum>
    <enum name="MODPILOT_PHASE">
      <description>Where the companion's mission stands.</description>
      <entry value="0" name="MODPILOT_PHASE_WAITING"><description>Waiting for the vehicle's and the target's telemetry.</description></entry>
      <entry value="1" name="MODPILOT_PHASE_FLYING"><description>A module is flying its mission.</description></entry>
      <entry value="2" name="MODPILOT_PHASE_SUCCEEDED"><description>The last module's mission succeeded.</description></entry>
      <entry value="3" name="MODPILOT_PHASE_FAILED"><description>The mission ended by crash, overtake, near miss or timeout.</description></entry>
      <entry value="4" name="MODPILOT_PHASE_LINK_LOST"><description>Telemetry is stale: the companion stopped commanding.</description></entry>
    </enum>
    <enum name="MODPILOT_TERMINATION">
      <description>Why a module's mission ended (the mission conditions of the paper, Eq. 5-8 and 11-14).</description>
      <entry value="0" name="MODPILOT_TERMINATION_NONE"><description>Not ended yet.</description></entry>
      <entry value="1" name="MODPILOT_TERMINATION_SUCCESS"><description>The success condition was met.</description></entry>
      <entry value="2" name="MODPILOT_TERMINATION_CRASH"><description>Altitude below the crash altitude.</description></entry>
      <entry value="3" name="MODPILOT_TERMINATION_OVERTAKE"><description>Aspect angle above the overtake limit.</description></entry>
      <entry value="4" name="MODPILOT_TERMINATION_TIMEOUT"><description>The mission's step limit was reached.</description></entry>
      <entry value="5" name="MODPILOT_TERMINATION_NEAR_MISS"><description>Closer to the target than the mission's minimum separation.</description></entry>
    </enum>
  </enums>
  <messages>
    <message id="45100" name="MODPILOT_MODULE_STATUS">
      <description>The companion's modular-policy status: which module flies, where the mission stands, and the geometry to the target.</description>
      <field type="uint64_t" name="time_usec" units="us">Vehicle time of the telemetry the status is based on (sim time since the vehicle started).</field>
      <field type="float" name="distance" units="m">D: 3-D distance from the UAV to the target.</field>
      <field type="float" name="aspect_angle" units="deg">AA: angle from the target's tail to the UAV, 0 directly behind, 180 directly in front.</field>
      <field type="float" name="heading_cross_angle" units="deg">HCA: heading difference, 0 same direction, 180 opposite.</field>
      <field type="uint16_t" name="handover_count">Number of module handovers so far in this mission.</field>
      <field type="uint16_t" name="mission_steps">Decisions taken by the active module.</field>
      <field type="uint8_t" name="active_module">Index of the active module in the module graph (0 = the first).</field>
      <field type="uint8_t" name="mission_phase" enum="MODPILOT_PHASE">Where the mission stands.</field>
      <field type="uint8_t" name="last_termination" enum="MODPILOT_TERMINATION">Why the last module's mission ended (NONE while flying).</field>
      <field type="char[16]" name="module_name">Name of the active module.</field>
    </message>
  </messages>
</mavlink>
