<?xml version="1.0"?>
<!--
  modpilot UAV type 1: a high-altitude, long-endurance UAV with ONE turbofan.
  Figures taken from public data on the Northrop Grumman RQ-4A Global Hawk class
  (span 116.2 ft, wing area 540 ft^2, one Rolls-Royce AE 3007H of ~7,050 lbf, gross
  weight up to 26,750 lb); flown here at a mid-mission weight of 20,000 lb.
  The aerodynamic coefficients are our own estimates for a very high aspect-ratio
  (AR 25) wing: slow in roll, heavy in inertia, low thrust-to-weight.
  See aircraft/README.md for the measured figures.

  Control conventions (the same as the aircraft that ship with JSBSim):
    fcs/aileron-cmd-norm  +1 = stick right  -> roll right
    fcs/elevator-cmd-norm +1 = stick forward -> nose down (elevator trailing edge down)
    fcs/rudder-cmd-norm   +1 = right pedal  -> nose right
    fcs/throttle-cmd-norm  0 = idle, 1 = full (military) thrust
-->
<fdm_config name="uav_type1" version="2.0" release="ALPHA"
    xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"
    xsi:noNamespaceSchemaLocation="http://jsbsim.sourceforge.net/JSBSim.xsd">

  <fileheader>
    <author> modpilot </author>
    <filecreationdate>2026-12-15</filecreationdate>
    <version>1.0</version>
    <description> High-altitude single-turbofan UAV (RQ-4A Global Hawk class) </description>
  </fileheader>

  <metrics>
    <wingarea unit="FT2"> 540.0 </wingarea>
    <wingspan unit="FT"> 116.2 </wingspan>
    <chord unit="FT"> 4.65 </chord>
    <htailarea unit="FT2"> 90.0 </htailarea>
    <htailarm unit="FT"> 20.0 </htailarm>
    <vtailarea unit="FT2"> 50.0 </vtailarea>
    <vtailarm unit="FT"> 20.0 </vtailarm>
    <location name="AERORP" unit="IN"> <x> 250 </x> <y> 0 </y> <z> 0 </z> </location>
    <location name="EYEPOINT" unit="IN"> <x> 40 </x> <y> 0 </y> <z> 10 </z> </location>
    <location name="VRP" unit="IN"> <x> 250 </x> <y> 0 </y> <z> 0 </z> </location>
  </metrics>

  <mass_balance>
    <ixx unit="SLUG*FT2"> 160000 </ixx>
    <iyy unit="SLUG*FT2"> 50000 </iyy>
    <izz unit="SLUG*FT2"> 200000 </izz>
    <ixz unit="SLUG*FT2"> 0 </ixz>
    <emptywt unit="LBS"> 14000 </emptywt>
    <location name="CG" unit="IN"> <x> 250 </x> <y> 0 </y> <z> 0 </z> </location>
  </mass_balance>

  <ground_reactions>
    <!-- Retractable tricycle gear; the world starts every flight with the gear up. -->
    <contact type="BOGEY" name="NOSE_LG">
      <location unit="IN"> <x> 60 </x> <y> 0 </y> <z> -60 </z> </location>
      <static_friction> 0.8 </static_friction>
      <dynamic_friction> 0.5 </dynamic_friction>
      <rolling_friction> 0.02 </rolling_friction>
      <spring_coeff unit="LBS/FT"> 10000 </spring_coeff>
      <damping_coeff unit="LBS/FT/SEC"> 2000 </damping_coeff>
      <max_steer unit="DEG"> 10 </max_steer>
      <brake_group> NONE </brake_group>
      <retractable>1</retractable>
    </contact>
    <contact type="BOGEY" name="LEFT_MLG">
      <location unit="IN"> <x> 270 </x> <y> -60 </y> <z> -60 </z> </location>
      <static_friction> 0.8 </static_friction>
      <dynamic_friction> 0.5 </dynamic_friction>
      <rolling_friction> 0.02 </rolling_friction>
      <spring_coeff unit="LBS/FT"> 30000 </spring_coeff>
      <damping_coeff unit="LBS/FT/SEC"> 6000 </damping_coeff>
      <max_steer unit="DEG"> 0 </max_steer>
      <brake_group> LEFT </brake_group>
      <retractable>1</retractable>
    </contact>
    <contact type="BOGEY" name="RIGHT_MLG">
      <location unit="IN"> <x> 270 </x> <y> 60 </y> <z> -60 </z> </location>
      <static_friction> 0.8 </static_friction>
      <dynamic_friction> 0.5 </dynamic_friction>
      <rolling_friction> 0.02 </rolling_friction>
      <spring_coeff unit="LBS/FT"> 30000 </spring_coeff>
      <damping_coeff unit="LBS/FT/SEC"> 6000 </damping_coeff>
      <max_steer unit="DEG"> 0 </max_steer>
      <brake_group> RIGHT </brake_group>
      <retractable>1</retractable>
    </contact>
    <!-- Airframe contact points: they take a ground impact with the gear up. -->
    <contact type="STRUCTURE" name="NOSE">
      <location unit="IN"> <x> 0 </x> <y> 0 </y> <z> -20 </z> </location>
      <static_friction> 1.0 </static_friction> <dynamic_friction> 0.8 </dynamic_friction>
      <spring_coeff unit="LBS/FT"> 40000 </spring_coeff>
      <damping_coeff unit="LBS/FT/SEC"> 20000 </damping_coeff>
    </contact>
    <contact type="STRUCTURE" name="BELLY">
      <location unit="IN"> <x> 250 </x> <y> 0 </y> <z> -30 </z> </location>
      <static_friction> 1.0 </static_friction> <dynamic_friction> 0.8 </dynamic_friction>
      <spring_coeff unit="LBS/FT"> 40000 </spring_coeff>
      <damping_coeff unit="LBS/FT/SEC"> 20000 </damping_coeff>
    </contact>
    <contact type="STRUCTURE" name="TAIL">
      <location unit="IN"> <x> 530 </x> <y> 0 </y> <z> -10 </z> </location>
      <static_friction> 1.0 </static_friction> <dynamic_friction> 0.8 </dynamic_friction>
      <spring_coeff unit="LBS/FT"> 40000 </spring_coeff>
      <damping_coeff unit="LBS/FT/SEC"> 20000 </damping_coeff>
    </contact>
    <contact type="STRUCTURE" name="LEFT_WINGTIP">
      <location unit="IN"> <x> 270 </x> <y> -697 </y> <z> 20 </z> </location>
      <static_friction> 1.0 </static_friction> <dynamic_friction> 0.8 </dynamic_friction>
      <spring_coeff unit="LBS/FT"> 20000 </spring_coeff>
      <damping_coeff unit="LBS/FT/SEC"> 10000 </damping_coeff>
    </contact>
    <contact type="STRUCTURE" name="RIGHT_WINGTIP">
      <location unit="IN"> <x> 270 </x> <y> 697 </y> <z> 20 </z> </location>
      <static_friction> 1.0 </static_friction> <dynamic_friction> 0.8 </dynamic_friction>
      <spring_coeff unit="LBS/FT"> 20000 </spring_coeff>
      <damping_coeff unit="LBS/FT/SEC"> 10000 </damping_coeff>
    </contact>
  </ground_reactions>

  <propulsion>
    <engine file="AE3007H">
      <feed>0</feed>
      <thruster file="direct">
        <location unit="IN"> <x> 330 </x> <y> 0 </y> <z> 0 </z> </location>
        <orient unit="DEG"> <roll> 0 </roll> <pitch> 0 </pitch> <yaw> 0 </yaw> </orient>
      </thruster>
    </engine>
    <tank type="FUEL">
      <location unit="IN"> <x> 250 </x> <y> 0 </y> <z> 0 </z> </location>
      <capacity unit="LBS"> 12000 </capacity>
      <contents unit="LBS"> 6000 </contents>
    </tank>
  </propulsion>

  <!-- the stabilised mode's inner loops (aircraft/systems/stabilised.xml; limits and gains from
       stabilised.toml beside this file): they run before <flight_control> in each frame, and only
       while the mode is engaged (fcs/stabilised/engaged) -->
  <system file="../systems/stabilised"/>

  <flight_control name="modpilot FCS: direct stick to surfaces">
    <channel name="Pitch">
      <summer name="fcs/pitch-trim-sum">
        <input>fcs/elevator-cmd-norm</input>
        <input>fcs/pitch-trim-cmd-norm</input>
        <clipto> <min>-1</min> <max>1</max> </clipto>
        <output>fcs/elevator-pos-norm</output>
      </summer>
      <aerosurface_scale name="fcs/elevator-control">
        <input>fcs/elevator-pos-norm</input>
        <range> <min>-0.25</min> <max>0.25</max> </range>
        <output>fcs/elevator-pos-rad</output>
      </aerosurface_scale>
    </channel>
    <channel name="Roll">
      <summer name="fcs/roll-trim-sum">
        <input>fcs/aileron-cmd-norm</input>
        <input>fcs/roll-trim-cmd-norm</input>
        <clipto> <min>-1</min> <max>1</max> </clipto>
        <output>fcs/right-aileron-pos-norm</output>
      </summer>
      <aerosurface_scale name="fcs/aileron-control">
        <input>fcs/right-aileron-pos-norm</input>
        <range> <min>-0.35</min> <max>0.35</max> </range>
        <output>fcs/right-aileron-pos-rad</output>
      </aerosurface_scale>
    </channel>
    <channel name="Yaw">
      <summer name="fcs/yaw-trim-sum">
        <input>fcs/rudder-cmd-norm</input>
        <input>fcs/yaw-trim-cmd-norm</input>
        <clipto> <min>-1</min> <max>1</max> </clipto>
        <output>fcs/rudder-pos-norm</output>
      </summer>
      <aerosurface_scale name="fcs/rudder-control">
        <input>fcs/rudder-pos-norm</input>
        <range> <min>-0.44</min> <max>0.44</max> </range>
        <output>fcs/rudder-pos-rad</output>
      </aerosurface_scale>
    </channel>
  </flight_control>

  <aerodynamics>
    <axis name="LIFT">
      <function name="aero/force/CL_alpha">
        <description>Lift from angle of attack, with stall past 14 deg</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <table>
            <independentVar>aero/alpha-rad</independentVar>
            <tableData>
              -1.57  0.00
              -0.40 -0.55
              -0.20 -0.80
               0.00  0.30
               0.24  1.62
               0.30  1.35
               0.45  1.05
               0.80  0.90
               1.57  0.00
            </tableData>
          </table>
        </product>
      </function>
      <function name="aero/force/CL_de">
        <description>Lift from elevator (trailing edge down = more lift)</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>fcs/elevator-pos-rad</property>
          <value>0.30</value>
        </product>
      </function>
      <function name="aero/force/CL_q">
        <description>Lift from pitch rate</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>aero/ci2vel</property>
          <property>velocities/q-aero-rad_sec</property>
          <value>4.0</value>
        </product>
      </function>
    </axis>

    <axis name="DRAG">
      <function name="aero/force/CD_basic">
        <description>Profile drag, rising steeply past the stall</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <table>
            <independentVar>aero/alpha-rad</independentVar>
            <tableData>
              -1.57  1.40
              -0.30  0.060
               0.00  0.020
               0.24  0.035
               0.35  0.150
               0.80  0.800
               1.57  1.400
            </tableData>
          </table>
        </product>
      </function>
      <function name="aero/force/CD_induced">
        <description>Induced drag k*CL^2, k = 1/(pi e AR), AR 25, e 0.85</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>aero/cl-squared</property>
          <value>0.015</value>
        </product>
      </function>
      <function name="aero/force/CD_beta">
        <description>Drag from sideslip</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <abs><property>aero/beta-rad</property></abs>
          <value>0.20</value>
        </product>
      </function>
      <function name="aero/force/CD_de">
        <description>Drag from elevator deflection</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <abs><property>fcs/elevator-pos-rad</property></abs>
          <value>0.03</value>
        </product>
      </function>
    </axis>

    <axis name="SIDE">
      <function name="aero/force/CY_beta">
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>aero/beta-rad</property>
          <value>-0.50</value>
        </product>
      </function>
      <function name="aero/force/CY_dr">
        <description>Right pedal pushes the fin left</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>fcs/rudder-pos-rad</property>
          <value>-0.12</value>
        </product>
      </function>
    </axis>

    <axis name="ROLL">
      <function name="aero/moment/Cl_beta">
        <description>Dihedral effect</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/bw-ft</property>
          <property>aero/beta-rad</property>
          <value>-0.06</value>
        </product>
      </function>
      <function name="aero/moment/Cl_p">
        <description>Roll damping (large for an AR-25 wing)</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/bw-ft</property>
          <property>aero/bi2vel</property>
          <property>velocities/p-aero-rad_sec</property>
          <value>-0.55</value>
        </product>
      </function>
      <function name="aero/moment/Cl_r">
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/bw-ft</property>
          <property>aero/bi2vel</property>
          <property>velocities/r-aero-rad_sec</property>
          <value>0.12</value>
        </product>
      </function>
      <function name="aero/moment/Cl_da">
        <description>Aileron power: positive = roll right</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/bw-ft</property>
          <property>fcs/right-aileron-pos-rad</property>
          <value>0.06</value>
        </product>
      </function>
      <function name="aero/moment/Cl_dr">
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/bw-ft</property>
          <property>fcs/rudder-pos-rad</property>
          <value>-0.004</value>
        </product>
      </function>
    </axis>

    <axis name="PITCH">
      <function name="aero/moment/Cm_0">
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/cbarw-ft</property>
          <value>0.03</value>
        </product>
      </function>
      <function name="aero/moment/Cm_alpha">
        <description>Static stability</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/cbarw-ft</property>
          <property>aero/alpha-rad</property>
          <value>-1.00</value>
        </product>
      </function>
      <function name="aero/moment/Cm_q">
        <description>Pitch damping</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/cbarw-ft</property>
          <property>aero/ci2vel</property>
          <property>velocities/q-aero-rad_sec</property>
          <value>-18.0</value>
        </product>
      </function>
      <function name="aero/moment/Cm_adot">
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/cbarw-ft</property>
          <property>aero/ci2vel</property>
          <property>aero/alphadot-rad_sec</property>
          <value>-6.0</value>
        </product>
      </function>
      <function name="aero/moment/Cm_de">
        <description>Elevator power: trailing edge down = nose down</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/cbarw-ft</property>
          <property>fcs/elevator-pos-rad</property>
          <value>-1.30</value>
        </product>
      </function>
    </axis>

    <axis name="YAW">
      <function name="aero/moment/Cn_beta">
        <description>Weathercock stability</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/bw-ft</property>
          <property>aero/beta-rad</property>
          <value>0.07</value>
        </product>
      </function>
      <function name="aero/moment/Cn_r">
        <description>Yaw damping</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/bw-ft</property>
          <property>aero/bi2vel</property>
          <property>velocities/r-aero-rad_sec</property>
          <value>-0.10</value>
        </product>
      </function>
      <function name="aero/moment/Cn_p">
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/bw-ft</property>
          <property>aero/bi2vel</property>
          <property>velocities/p-aero-rad_sec</property>
          <value>-0.02</value>
        </product>
      </function>
      <function name="aero/moment/Cn_dr">
        <description>Rudder power: right pedal = nose right</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/bw-ft</property>
          <property>fcs/rudder-pos-rad</property>
          <value>0.03</value>
        </product>
      </function>
      <function name="aero/moment/Cn_da">
        <description>Adverse yaw</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/bw-ft</property>
          <property>fcs/right-aileron-pos-rad</property>
          <value>-0.004</value>
        </product>
      </function>
    </axis>
  </aerodynamics>
</fdm_config>
