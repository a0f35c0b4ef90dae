<?xml version="1.0"?>
<!--
  The stabilised flight mode's inner loops (ArduPlane FBWA, PX4 Stabilized) as a JSBSim system:
  one structure for every aircraft, included by its XML before its <flight_control>
  (<system file="../systems/stabilised"/>), so that it runs first in each frame and the
  surface commands it writes are flown in the same frame.

  The numbers are not here: sitl/stabilised.py writes the aircraft's limits and gains from
  its stabilised.toml into the fcs/stabilised/gain/* properties when the mode engages, and the
  pilot's targets into fcs/stabilised/*-target-rad and its pedal into fcs/stabilised/yaw-cmd-norm
  (and the throttle) at every step. The
  equations, term for term, are those of sitl.stabilised.Stabiliser, the reference that
  tests/sitl/test_stabilised_fcs.py flies this system against:

    k       = clip(qbar_ref / max(qbar, 1 Pa), scale_min, scale_max)
    roll:     aileron   = k (P e_phi - D p) + I_phi,                       e_phi = phi_t - phi
    pitch:    nose_up   = k (P e_theta - D (q - q_turn)) + I_theta,        q_turn = g sin^2(phi) / (V max(cos(phi), 0.3))
    yaw:      rudder    = pedal + k (B beta - R (r - r_turn)),             r_turn = g sin(phi) / V
    elevator = -nose_up (+1 is stick forward: nose down); every surface clipped to [-1, 1]
    I += k Ki dt e, bounded to +-I_max, frozen while its surface is saturated in the increment's
    direction (clamping anti-windup).

  The loops read the attitude and body rates of the frame before (fcs/stabilised/sample/*,
  latched at the end of each frame) with the air data JSBSim computed in that frame: the sample
  a per-frame loop outside JSBSim read, so both fly the same law at the same instants.

  The channel runs only while fcs/stabilised/engaged is 1 (the stabilised mode); in manual mode
  the pilot's controls go to fcs/*-cmd-norm untouched.
-->
<system name="modpilot stabilised mode">

  <!-- set by sitl.stabilised.JsbsimLoops -->
  <property value="0">fcs/stabilised/engaged</property>
  <!-- the pilot's targets, once per control period: clip(aileron_norm) x roll limit, -clip(elevator_norm)
       x pitch limit (sitl.stabilised.Stabiliser.targets_rad), rudder_norm added to the yaw loop -->
  <property value="0">fcs/stabilised/roll-target-rad</property>
  <property value="0">fcs/stabilised/pitch-target-rad</property>
  <property value="0">fcs/stabilised/yaw-cmd-norm</property>
  <property value="6380">fcs/stabilised/gain/reference-qbar-pa</property>
  <property value="0.5">fcs/stabilised/gain/scale-min</property>
  <property value="2.5">fcs/stabilised/gain/scale-max</property>
  <property value="0">fcs/stabilised/gain/roll-p</property>
  <property value="0">fcs/stabilised/gain/roll-i-per-frame</property>   <!-- roll_i_per_s x frame -->
  <property value="0">fcs/stabilised/gain/roll-rate-d</property>
  <property value="0">fcs/stabilised/gain/roll-i-max</property>
  <property value="0">fcs/stabilised/gain/pitch-p</property>
  <property value="0">fcs/stabilised/gain/pitch-i-per-frame</property>
  <property value="0">fcs/stabilised/gain/pitch-rate-d</property>
  <property value="0">fcs/stabilised/gain/pitch-i-max</property>
  <property value="0">fcs/stabilised/gain/sideslip-p</property>
  <property value="0">fcs/stabilised/gain/yaw-rate-d</property>
  <!-- the frame before's attitude and rates: written at the end of each frame, and at engagement -->
  <property value="0">fcs/stabilised/sample/phi-rad</property>
  <property value="0">fcs/stabilised/sample/theta-rad</property>
  <property value="0">fcs/stabilised/sample/p-rad_sec</property>
  <property value="0">fcs/stabilised/sample/q-rad_sec</property>
  <property value="0">fcs/stabilised/sample/r-rad_sec</property>
  <!-- the integrators (aileron, nose-up elevator): zeroed at engagement -->
  <property value="0">fcs/stabilised/roll-integrator</property>
  <property value="0">fcs/stabilised/pitch-integrator</property>

  <channel name="Stabilised" execute="fcs/stabilised/engaged">

    <!-- gain schedule: a surface's moment goes with qbar (aero/qbar-psf x 47.880258980336 = Pa) -->
    <fcs_function name="fcs/stabilised/gain-scale">
      <function>
        <max>
          <property>fcs/stabilised/gain/scale-min</property>
          <min>
            <property>fcs/stabilised/gain/scale-max</property>
            <quotient>
              <property>fcs/stabilised/gain/reference-qbar-pa</property>
              <max> <product> <property>aero/qbar-psf</property> <value>47.880258980336</value> </product>
                    <value>1.0</value> </max>
            </quotient>
          </min>
        </max>
      </function>
    </fcs_function>

    <fcs_function name="fcs/stabilised/tas-mps">  <!-- V, at least 1 m/s (ft/s x 0.3048) -->
      <function>
        <max> <product> <property>velocities/vt-fps</property> <value>0.3048</value> </product>
              <value>1.0</value> </max>
      </function>
    </fcs_function>

    <fcs_function name="fcs/stabilised/sin-phi">
      <function> <sin> <property>fcs/stabilised/sample/phi-rad</property> </sin> </function>
    </fcs_function>

    <!-- roll: bank error, roll rate damped, integrated -->
    <fcs_function name="fcs/stabilised/roll-error-rad">
      <function>
        <difference>
          <property>fcs/stabilised/roll-target-rad</property>
          <property>fcs/stabilised/sample/phi-rad</property>
        </difference>
      </function>
    </fcs_function>
    <fcs_function name="fcs/stabilised/aileron-law">
      <function>
        <sum>
          <product>
            <property>fcs/stabilised/gain-scale</property>
            <difference>
              <product> <property>fcs/stabilised/gain/roll-p</property> <property>fcs/stabilised/roll-error-rad</property> </product>
              <product> <property>fcs/stabilised/gain/roll-rate-d</property> <property>fcs/stabilised/sample/p-rad_sec</property> </product>
            </difference>
          </product>
          <property>fcs/stabilised/roll-integrator</property>
        </sum>
      </function>
    </fcs_function>
    <fcs_function name="fcs/stabilised/roll-increment">
      <function>
        <product>
          <property>fcs/stabilised/gain-scale</property>
          <property>fcs/stabilised/gain/roll-i-per-frame</property>
          <property>fcs/stabilised/roll-error-rad</property>
        </product>
      </function>
    </fcs_function>
    <fcs_function name="fcs/stabilised/roll-integrator-next">
      <function>
        <ifthen>
          <and>
            <ge> <abs> <property>fcs/stabilised/aileron-law</property> </abs> <value>1.0</value> </ge>
            <gt> <product> <property>fcs/stabilised/aileron-law</property>
                           <property>fcs/stabilised/roll-increment</property> </product> <value>0.0</value> </gt>
          </and>
          <property>fcs/stabilised/roll-integrator</property>
          <max>
            <product> <value>-1</value> <property>fcs/stabilised/gain/roll-i-max</property> </product>
            <min>
              <property>fcs/stabilised/gain/roll-i-max</property>
              <sum> <property>fcs/stabilised/roll-integrator</property> <property>fcs/stabilised/roll-increment</property> </sum>
            </min>
          </max>
        </ifthen>
      </function>
      <output>fcs/stabilised/roll-integrator</output>
    </fcs_function>

    <!-- pitch: the level turn's pitch rate is not damped away; + elevator is nose down -->
    <fcs_function name="fcs/stabilised/pitch-error-rad">
      <function>
        <difference>
          <property>fcs/stabilised/pitch-target-rad</property>
          <property>fcs/stabilised/sample/theta-rad</property>
        </difference>
      </function>
    </fcs_function>
    <fcs_function name="fcs/stabilised/turn-pitch-rate-rps">
      <function>
        <quotient>
          <product> <value>9.80665</value>
                    <property>fcs/stabilised/sin-phi</property>
                    <property>fcs/stabilised/sin-phi</property> </product>
          <product> <property>fcs/stabilised/tas-mps</property>
                    <max> <cos> <property>fcs/stabilised/sample/phi-rad</property> </cos> <value>0.3</value> </max> </product>
        </quotient>
      </function>
    </fcs_function>
    <fcs_function name="fcs/stabilised/nose-up-law">
      <function>
        <sum>
          <product>
            <property>fcs/stabilised/gain-scale</property>
            <difference>
              <product> <property>fcs/stabilised/gain/pitch-p</property> <property>fcs/stabilised/pitch-error-rad</property> </product>
              <product> <property>fcs/stabilised/gain/pitch-rate-d</property>
                        <difference> <property>fcs/stabilised/sample/q-rad_sec</property>
                                     <property>fcs/stabilised/turn-pitch-rate-rps</property> </difference> </product>
            </difference>
          </product>
          <property>fcs/stabilised/pitch-integrator</property>
        </sum>
      </function>
    </fcs_function>
    <fcs_function name="fcs/stabilised/pitch-increment">
      <function>
        <product>
          <property>fcs/stabilised/gain-scale</property>
          <property>fcs/stabilised/gain/pitch-i-per-frame</property>
          <property>fcs/stabilised/pitch-error-rad</property>
        </product>
      </function>
    </fcs_function>
    <fcs_function name="fcs/stabilised/pitch-integrator-next">
      <function>
        <ifthen>
          <and>
            <ge> <abs> <property>fcs/stabilised/nose-up-law</property> </abs> <value>1.0</value> </ge>
            <gt> <product> <property>fcs/stabilised/nose-up-law</property>
                           <property>fcs/stabilised/pitch-increment</property> </product> <value>0.0</value> </gt>
          </and>
          <property>fcs/stabilised/pitch-integrator</property>
          <max>
            <product> <value>-1</value> <property>fcs/stabilised/gain/pitch-i-max</property> </product>
            <min>
              <property>fcs/stabilised/gain/pitch-i-max</property>
              <sum> <property>fcs/stabilised/pitch-integrator</property> <property>fcs/stabilised/pitch-increment</property> </sum>
            </min>
          </max>
        </ifthen>
      </function>
      <output>fcs/stabilised/pitch-integrator</output>
    </fcs_function>

    <!-- yaw: sideslip to zero (beta > 0: nose left of the wind -> right pedal), yaw rate damped
         about a coordinated turn's; the pilot's pedal on top -->
    <fcs_function name="fcs/stabilised/rudder-law">
      <function>
        <sum>
          <property>fcs/stabilised/yaw-cmd-norm</property>
          <product>
            <property>fcs/stabilised/gain-scale</property>
            <difference>
              <product> <property>fcs/stabilised/gain/sideslip-p</property> <property>aero/beta-rad</property> </product>
              <product> <property>fcs/stabilised/gain/yaw-rate-d</property>
                        <difference>
                          <property>fcs/stabilised/sample/r-rad_sec</property>
                          <quotient> <product> <value>9.80665</value> <property>fcs/stabilised/sin-phi</property> </product>
                                     <property>fcs/stabilised/tas-mps</property> </quotient>
                        </difference> </product>
            </difference>
          </product>
        </sum>
      </function>
    </fcs_function>

    <!-- the surface commands the aircraft's own <flight_control> flies in this frame -->
    <pure_gain name="fcs/stabilised/aileron-cmd">
      <input>fcs/stabilised/aileron-law</input> <gain>1</gain>
      <clipto> <min>-1</min> <max>1</max> </clipto>
      <output>fcs/aileron-cmd-norm</output>
    </pure_gain>
    <pure_gain name="fcs/stabilised/elevator-cmd">
      <input>fcs/stabilised/nose-up-law</input> <gain>-1</gain>
      <clipto> <min>-1</min> <max>1</max> </clipto>
      <output>fcs/elevator-cmd-norm</output>
    </pure_gain>
    <pure_gain name="fcs/stabilised/rudder-cmd">
      <input>fcs/stabilised/rudder-law</input> <gain>1</gain>
      <clipto> <min>-1</min> <max>1</max> </clipto>
      <output>fcs/rudder-cmd-norm</output>
    </pure_gain>

    <!-- latch this frame's attitude and rates for the next frame's loops -->
    <pure_gain name="fcs/stabilised/latch-phi"> <input>attitude/phi-rad</input> <gain>1</gain>
      <output>fcs/stabilised/sample/phi-rad</output> </pure_gain>
    <pure_gain name="fcs/stabilised/latch-theta"> <input>attitude/theta-rad</input> <gain>1</gain>
      <output>fcs/stabilised/sample/theta-rad</output> </pure_gain>
    <pure_gain name="fcs/stabilised/latch-p"> <input>velocities/p-rad_sec</input> <gain>1</gain>
      <output>fcs/stabilised/sample/p-rad_sec</output> </pure_gain>
    <pure_gain name="fcs/stabilised/latch-q"> <input>velocities/q-rad_sec</input> <gain>1</gain>
      <output>fcs/stabilised/sample/q-rad_sec</output> </pure_gain>
    <pure_gain name="fcs/stabilised/latch-r"> <input>velocities/r-rad_sec</input> <gain>1</gain>
      <output>fcs/stabilised/sample/r-rad_sec</output> </pure_gain>
  </channel>
</system>
