<?xml version="1.0"?>
<!--
  landsim: Skywalker X8 flying wing, JSBSim definition.
  Frames and units: JSBSim structural frame (x aft, y right, z up), metres,
  origin at the nose tip, z = 0 on the thrust line. Everything below is in SI
  units with an explicit unit attribute; JSBSim converts on load.
-->
<fdm_config name="x8" version="2.0" release="BETA"
            xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"
            xsi:noNamespaceSchemaLocation="http://jsbsim.sourceforge.net/JSBSim.xsd">

  <fileheader>
    <author>landsim project</author>
    <filecreationdate>2026-12-13</filecreationdate>
    <version>1.0</version>
    <description>
      Skywalker X8 flying wing (2.1 m span) for landsim's closed-loop landing
      simulation, with a tricycle gear, a nose camera and an electric pusher
      added by the project. Written for this project from the published
      parameter set; not derived from any other JSBSim X8 file.
    </description>
    <reference refID="Gryte2018"
               author="K. Gryte, R. Hann, M. Alam, J. Rohac, T. A. Johansen, T. I. Fossen"
               title="Aerodynamic modeling of the Skywalker X8 Fixed-Wing Unmanned Aerial Vehicle, Int. Conf. on Unmanned Aircraft Systems (ICUAS), Dallas, pp. 826-835, doi:10.1109/ICUAS.2018.8453370"
               date="2018"/>
    <reference refID="Gryte2018sim"
               author="K. Gryte"
               title="Companion simulator github.com/krisgry/x8 (x8_param.mat, forces.m, README: C_m_alpha=-0.4629, C_m_0=0.0227, C_m_delta_e=-0.2292 from flight experience, C_n_r x 6, C_l_0=C_n_0=C_Y_0=0 by symmetry; inertia from rough initial tests)"
               date="2018"/>
    <reference refID="fcat"
               author="NTNU (rukleiven/fcat icing simulator)"
               title="fcat/skywalker8.py SkywalkerX8Constants (mass 3.365 kg, Ixx 0.340, Iyy 0.165, Izz 0.400, Ixz -0.031 kg m2) and fcat/skywalkerX8_data/long_coeff_data.py (clean-wing CFD tables C_L, C_D, C_m versus alpha, -4..18 deg)"
               date="2020"/>
    <reference refID="pyfly"
               author="E. Bohn (eivindeb/pyfly)"
               title="pyfly_config.json: X8 elevon limits +-30 deg, rate 3.49 rad/s, 2nd-order servo w0=100 rad/s zeta=1.71"
               date="2019"/>
    <note>
      Aerodynamics: Gryte 2018 companion-simulator coefficient set, linear in
      alpha, about the CG. Added by landsim: a stall model (lift table, drag
      increment), tricycle gear, STRUCTURE crash contacts, camera and gear
      point masses, electric motor + 13x8 pusher, virtual elevator/aileron
      actuators with elevon outputs, nose-wheel steering. The real X8 has no
      landing gear and no rudder. See aircraft/README.md.
    </note>
  </fileheader>

  <!--
    METRICS
    S = 0.75 m2, b = 2.1 m, c = 0.3571 m: Gryte 2018 (x8_param.mat), unchanged.
    No tail surfaces (flying wing): tail areas and arms are zero.
    AERORP = CG = (0.40, 0, 0): Gryte's moment coefficients are given about the
    CG, so the aerodynamic reference point is put exactly on the CG computed
    by mass_balance below (the empty CG is placed so that the loaded CG lands
    here). Static stability then comes from C_m_alpha = -0.4629 alone, as in
    Gryte's model; no extra moment arm is introduced.
    EYEPOINT: the gimballed camera's position (camera point mass below).
    VRP: on the CG, so the position JSBSim reports is the CG.
  -->
  <metrics>
    <wingarea unit="M2"> 0.75 </wingarea>
    <wingspan unit="M"> 2.1 </wingspan>
    <chord unit="M"> 0.3571 </chord>
    <htailarea unit="M2"> 0.0 </htailarea>
    <htailarm unit="M"> 0.0 </htailarm>
    <vtailarea unit="M2"> 0.0 </vtailarea>
    <vtailarm unit="M"> 0.0 </vtailarm>
    <location name="AERORP" unit="M">
      <x> 0.40 </x>
      <y> 0.0 </y>
      <z> 0.0 </z>
    </location>
    <location name="EYEPOINT" unit="M">
      <x> 0.10 </x>
      <y> 0.0 </y>
      <z> -0.07 </z>
    </location>
    <location name="VRP" unit="M">
      <x> 0.40 </x>
      <y> 0.0 </y>
      <z> 0.0 </z>
    </location>
  </metrics>

  <!--
    MASS AND BALANCE
    Airframe (flying X8 with battery and avionics, as in Gryte 2018):
      3.364 kg (Gryte 2018, x8_param.mat). The bare X8 frame is ~0.8 kg
      (http://au.tono.my/log/20130328-airframe-assembly.html).
    Inertia: the fcat icing simulator from the same NTNU group
      (Ixx 0.340, Iyy 0.165, Izz 0.400, Ixz -0.031 kg m2 at 3.365 kg) is used
      INSTEAD of Gryte's Jx 1.229, Jy 0.1702, Jz 0.8808, Jxz 0.9343 kg m2.
      Why: Gryte's README calls its inertia "very rough initial tests", and
      that set is not physical: Jx*Jz - Jxz^2 = 0.21 is small and the tensor
      has its principal x axis tilted ~40 deg from body x (roll/yaw coupling no
      flying wing of this shape has); and Jx 1.23 kg m2 = m b^2/12 is the
      value of the whole 3.4 kg spread evenly along the span, whereas the
      X8's ~0.8 kg foam airframe (build log above) carries battery, avionics
      and payload in the centre pod. The fcat values fit that mass layout
      and are mutually consistent.
      Sign: with negated_crossproduct_inertia="true" (JSBSim's default, stated
      here explicitly) <ixz> is the inertia-tensor element J_xz = -int(x z dm),
      given in the structural frame; fcat writes I_xz = -0.031 straight into
      its inertia matrix, so the same -0.031 goes here (the xz element keeps
      its sign between body and structural frames). JSBSim reports the tensor
      element, point masses included, as inertia/ixz-slugs_ft2.
    Empty CG: placed at (0.4351, 0, 0.0239) so that with the point masses
      below the loaded CG is exactly (0.400, 0, 0.000) = AERORP, on the
      thrust line. Changed from Gryte: only the location is chosen, Gryte
      gives no CG position (its moments are about "the CG").
    Point masses (landsim additions), total 0.75 kg:
      gimballed camera 0.40 kg under the nose;
      tricycle gear 0.35 kg (nose leg 0.10, each main 0.125) at mid-leg.
    Total 4.114 kg (landsim wants 4-10 kg). JSBSim adds the point masses'
      parallel-axis terms to the inertia; the resulting totals are listed in
      aircraft/README.md.
    Loading (landsim, scenario [airframe] mass_kg and cg_offset_m): two more
      point masses, load-fore and load-aft, in the centre pod 0.10 m before
      and behind the CG on the thrust line, both 0 kg here, so this file's
      aircraft is the one described above. landsim's dynamics writes their
      weights (inertia/pointmass-weight-lbs[4] and [5]) before the trim: the
      change of mass dm = mass_kg - 4.114 kg is split evenly between them
      and M dx / 0.20 m is moved from one to the other, 0.20 m apart (M the
      new total, dx the CG shift, + forward), so the CG moves by dx. The
      inertia gains their parallel-axis terms: dm (0.10 m)^2 for a change of
      mass (+0.007 kg m2 in Iyy at 4.8 kg), -M dx^2 for a shift (-0.0016
      kg m2 at 2 cm). A weight may be negative: a load lighter than the
      nominal one (a smaller battery) or load moved away from that station.
  -->
  <mass_balance negated_crossproduct_inertia="true">
    <ixx unit="KG*M2"> 0.340 </ixx>
    <iyy unit="KG*M2"> 0.165 </iyy>
    <izz unit="KG*M2"> 0.400 </izz>
    <ixy unit="KG*M2"> 0.0 </ixy>
    <ixz unit="KG*M2"> -0.031 </ixz>
    <iyz unit="KG*M2"> 0.0 </iyz>
    <emptywt unit="KG"> 3.364 </emptywt>
    <location name="CG" unit="M">
      <x> 0.435077 </x>
      <y> 0.0 </y>
      <z> 0.023930 </z>
    </location>
    <pointmass name="camera-gimbal">
      <weight unit="KG"> 0.40 </weight>
      <location unit="M">
        <x> 0.10 </x>
        <y> 0.0 </y>
        <z> -0.07 </z>
      </location>
    </pointmass>
    <pointmass name="nose-gear">
      <weight unit="KG"> 0.10 </weight>
      <location unit="M">
        <x> 0.12 </x>
        <y> 0.0 </y>
        <z> -0.15 </z>
      </location>
    </pointmass>
    <pointmass name="left-main-gear">
      <weight unit="KG"> 0.125 </weight>
      <location unit="M">
        <x> 0.52 </x>
        <y> -0.32 </y>
        <z> -0.15 </z>
      </location>
    </pointmass>
    <pointmass name="right-main-gear">
      <weight unit="KG"> 0.125 </weight>
      <location unit="M">
        <x> 0.52 </x>
        <y> 0.32 </y>
        <z> -0.15 </z>
      </location>
    </pointmass>
    <pointmass name="load-fore">
      <weight unit="KG"> 0.0 </weight>
      <location unit="M">
        <x> 0.30 </x>
        <y> 0.0 </y>
        <z> 0.0 </z>
      </location>
    </pointmass>
    <pointmass name="load-aft">
      <weight unit="KG"> 0.0 </weight>
      <location unit="M">
        <x> 0.50 </x>
        <y> 0.0 </y>
        <z> 0.0 </z>
      </location>
    </pointmass>
  </mass_balance>

  <!--
    GROUND REACTIONS (landsim addition: the real X8 lands on its belly)
    Contact unit indexes (gear/unit[i]/...), in definition order:
      0  NOSE        BOGEY      nose wheel, steerable (max 20 deg)
      1  LEFT_MAIN   BOGEY      brake group LEFT
      2  RIGHT_MAIN  BOGEY      brake group RIGHT
      3  LEFT_TIP    STRUCTURE  left wingtip (lower end of the winglet)
      4  RIGHT_TIP   STRUCTURE  right wingtip
      5  NOSE_TIP    STRUCTURE  fuselage nose
      6  TAIL_PROP   STRUCTURE  lowest point of the pusher propeller disc
      7  BELLY       STRUCTURE  fuselage belly / gear mounting plate
    landsim treats WOW on any STRUCTURE unit (3..7) as a crash.
    Property names (JSBSim 1.3.3): BOGEY units are gear/unit[i]/WOW,
    gear/unit[i]/compression-ft, ...; STRUCTURE units keep the same index
    but live under contact/unit[i]/WOW, contact/unit[i]/compression-ft, ...
    (there is no gear/unit[3..7]). gear/wow is true if any unit touches.

    Geometry (structural frame, m). CG at x = 0.40, thrust line z = 0.
      Wheels touch at z = -0.26 when the legs are extended. Nose wheel at
      x = 0.12, mains at x = 0.52, y = +-0.32 (0.64 m track: widened from
      0.40 m so that a crabbed crosswind touchdown and roll-out does not tip
      the aircraft onto a wingtip). The mains are
      0.12 m behind the CG, so the nose wheel carries 30 % of the weight
      (12.1 N) and each main 35 % (14.1 N).
      Tail strike: the propeller tip (13 in disc at x = 0.80) is the lowest
      aft point, z = -0.165, 0.28 m behind the main wheels. Pitch attitude at
      which it touches when rolling on the mains: 18.7 deg with extended legs,
      13.1 deg at static compression, 9 deg with 2 cm of extra
      compression; so an 8-10 deg flare on the mains is clear (measured: a
      flared touchdown at 7 deg pitch is clean, a 16 deg one strikes unit 6).
      Wingtip strike: 0.19 m above ground at 0.73 m outboard of a main wheel,
      i.e. ~14.6 deg of bank with both mains on the ground.
      Belly: z = -0.16, i.e. 0.10 m above the extended-wheel contact height
      and 0.07 m above the static one: it touches only when a leg is
      over-compressed (collapsed) by a very hard arrival; a 1 m/s touchdown
      compresses the legs ~3.3 cm, a 0.6 m drop ~8 cm.
      Resting on the gear, the CG is 0.23 m above the ground.
    Springs: sized for 3 cm static compression (k = load / 0.03 m):
      nose 12.1 N -> 400 N/m, mains 14.1 N -> 470 N/m.
    Dampers: ~0.8 of critical, c = 0.8 * 2 sqrt(k m_share): nose 36, mains
      42 N s/m (same on rebound). Measured: 3.0 cm static compression on all
      three legs, one small overshoot after a 0.3 m drop.
    Steering: nose wheel +-20 deg (0.40 m wheelbase: 1.1 m turn radius).
    Friction: static 0.8 / dynamic 0.5 (rubber on asphalt), rolling 0.04.
    STRUCTURE units: stiff (4000 N/m) so that they register WOW quickly.
  -->
  <ground_reactions>
    <contact type="BOGEY" name="NOSE">
      <location unit="M">
        <x> 0.12 </x>
        <y> 0.0 </y>
        <z> -0.26 </z>
      </location>
      <static_friction> 0.8 </static_friction>
      <dynamic_friction> 0.5 </dynamic_friction>
      <rolling_friction> 0.04 </rolling_friction>
      <spring_coeff unit="N/M"> 400.0 </spring_coeff>
      <damping_coeff unit="N/M/SEC"> 36.0 </damping_coeff>
      <damping_coeff_rebound unit="N/M/SEC"> 36.0 </damping_coeff_rebound>
      <max_steer unit="DEG"> 20.0 </max_steer>
      <brake_group> NONE </brake_group>
      <retractable> 0 </retractable>
    </contact>
    <contact type="BOGEY" name="LEFT_MAIN">
      <location unit="M">
        <x> 0.52 </x>
        <y> -0.32 </y>
        <z> -0.26 </z>
      </location>
      <static_friction> 0.8 </static_friction>
      <dynamic_friction> 0.5 </dynamic_friction>
      <rolling_friction> 0.04 </rolling_friction>
      <spring_coeff unit="N/M"> 470.0 </spring_coeff>
      <damping_coeff unit="N/M/SEC"> 42.0 </damping_coeff>
      <damping_coeff_rebound unit="N/M/SEC"> 42.0 </damping_coeff_rebound>
      <max_steer unit="DEG"> 0.0 </max_steer>
      <brake_group> LEFT </brake_group>
      <retractable> 0 </retractable>
    </contact>
    <contact type="BOGEY" name="RIGHT_MAIN">
      <location unit="M">
        <x> 0.52 </x>
        <y> 0.32 </y>
        <z> -0.26 </z>
      </location>
      <static_friction> 0.8 </static_friction>
      <dynamic_friction> 0.5 </dynamic_friction>
      <rolling_friction> 0.04 </rolling_friction>
      <spring_coeff unit="N/M"> 470.0 </spring_coeff>
      <damping_coeff unit="N/M/SEC"> 42.0 </damping_coeff>
      <damping_coeff_rebound unit="N/M/SEC"> 42.0 </damping_coeff_rebound>
      <max_steer unit="DEG"> 0.0 </max_steer>
      <brake_group> RIGHT </brake_group>
      <retractable> 0 </retractable>
    </contact>
    <contact type="STRUCTURE" name="LEFT_TIP">
      <location unit="M">
        <x> 0.90 </x>
        <y> -1.05 </y>
        <z> -0.04 </z>
      </location>
      <static_friction> 0.8 </static_friction>
      <dynamic_friction> 0.5 </dynamic_friction>
      <spring_coeff unit="N/M"> 4000.0 </spring_coeff>
      <damping_coeff unit="N/M/SEC"> 100.0 </damping_coeff>
    </contact>
    <contact type="STRUCTURE" name="RIGHT_TIP">
      <location unit="M">
        <x> 0.90 </x>
        <y> 1.05 </y>
        <z> -0.04 </z>
      </location>
      <static_friction> 0.8 </static_friction>
      <dynamic_friction> 0.5 </dynamic_friction>
      <spring_coeff unit="N/M"> 4000.0 </spring_coeff>
      <damping_coeff unit="N/M/SEC"> 100.0 </damping_coeff>
    </contact>
    <contact type="STRUCTURE" name="NOSE_TIP">
      <location unit="M">
        <x> 0.0 </x>
        <y> 0.0 </y>
        <z> -0.05 </z>
      </location>
      <static_friction> 0.8 </static_friction>
      <dynamic_friction> 0.5 </dynamic_friction>
      <spring_coeff unit="N/M"> 4000.0 </spring_coeff>
      <damping_coeff unit="N/M/SEC"> 100.0 </damping_coeff>
    </contact>
    <contact type="STRUCTURE" name="TAIL_PROP">
      <location unit="M">
        <x> 0.80 </x>
        <y> 0.0 </y>
        <z> -0.165 </z>
      </location>
      <static_friction> 0.8 </static_friction>
      <dynamic_friction> 0.5 </dynamic_friction>
      <spring_coeff unit="N/M"> 4000.0 </spring_coeff>
      <damping_coeff unit="N/M/SEC"> 100.0 </damping_coeff>
    </contact>
    <contact type="STRUCTURE" name="BELLY">
      <location unit="M">
        <x> 0.40 </x>
        <y> 0.0 </y>
        <z> -0.16 </z>
      </location>
      <static_friction> 0.8 </static_friction>
      <dynamic_friction> 0.5 </dynamic_friction>
      <spring_coeff unit="N/M"> 4000.0 </spring_coeff>
      <damping_coeff unit="N/M/SEC"> 100.0 </damping_coeff>
    </contact>
  </ground_reactions>

  <!--
    PROPULSION (landsim addition; Gryte's simulator uses the Aerosonde thrust
    model of Beard and McLain instead)
    Electric motor, 600 W shaft power (Engines/x8_motor.xml), driving a 13x8
    fixed-pitch two-blade pusher (Engines/x8_prop_13x8.xml); sources and
    caveats in those files. JSBSim finds both in this aircraft's Engines/
    folder. Thrust along body x through the CG height (z = 0), so thrust
    makes no pitching moment; the disc is at the rear of the fuselage pod
    (x = 0.80 m). Sense 1: the motor torque reaction rolls the aircraft
    to the left; at approach power it needs fcs/roll-trim-cmd-norm ~ +0.014
    (0.4 deg of aileron), which JSBSim's longitudinal trim does not set.
    Throttle: fcs/throttle-cmd-norm[0] in [0, 1], clipped in flight_control.
    Motor torque limit (flight_control, Throttle channel): JSBSim's electric
    engine delivers throttle x power at any RPM, so at 0 RPM its torque
    (power / omega) is unbounded; this throws the aircraft over on the first
    throttle step and breaks the trim (a known limitation, JSBSim issues #1269
    and #333: "increase gently the throttle position"). The throttle channel
    therefore caps the power at Q_max x omega with Q_max = 1.0 N m, i.e. the
    constant-torque (current-limited) region a real brushless motor + ESC has
    below ~5700 RPM; above it the motor is power-limited (600 W) as before.
    The limit uses the propeller RPM of the previous time step.
    fcs/throttle-pos-norm[0] is the power fraction actually delivered
    (times fcs/motor-power-scale, 1 unless a scenario's [airframe]
    motor_power_scale says otherwise; see the Throttle channel).
    From rest, full throttle reaches ~4400 RPM in 0.5 s; static thrust at
    full throttle ~28 N (2.8 kgf, thrust/weight 0.69).
  -->
  <propulsion>
    <engine file="x8_motor">
      <thruster file="x8_prop_13x8">
        <location unit="M">
          <x> 0.80 </x>
          <y> 0.0 </y>
          <z> 0.0 </z>
        </location>
        <orient unit="DEG">
          <roll> 0.0 </roll>
          <pitch> 0.0 </pitch>
          <yaw> 0.0 </yaw>
        </orient>
        <sense> 1 </sense>
        <p_factor> 0.0 </p_factor>
      </thruster>
    </engine>
  </propulsion>

  <!--
    FLIGHT CONTROL
    Gryte's coefficients use virtual surfaces: delta_e (symmetric elevon) and
    delta_a (antisymmetric elevon), in radians. Conventions (JSBSim's):
      fcs/elevator-cmd-norm in [-1, 1]: positive = trailing edge down =
        nose-down moment (C_m_delta_e = -0.2292 < 0).
      fcs/aileron-cmd-norm in [-1, 1]: positive = right roll (right wing
        down; C_l_delta_a = +0.12019 > 0).
      fcs/rudder-cmd-norm in [-1, 1]: NO rudder surface (the X8 has none);
        it only steers the nose wheel through fcs/steer-cmd-norm
        (positive = steer right, max 20 deg).
      fcs/throttle-cmd-norm[0] in [0, 1].
    The trim routine of JSBSim writes the pitch/roll/yaw trim properties
    (fcs/pitch-trim-cmd-norm etc.), so each channel adds them to the command.
    Deflection limit +-30 deg (0.5236 rad) on both virtual surfaces, as the
    elevon limit in pyfly's X8 configuration; rate limit 3.49 rad/s (200
    deg/s, pyfly); first-order servo lag 32 rad/s = the dominant pole of
    pyfly's 2nd-order servo (w0 = 100 rad/s, zeta = 1.71).
    Elevons for display: left = delta_e + delta_a, right = delta_e - delta_a
    (positive = trailing edge down). The two virtual surfaces are limited
    separately, so a displayed elevon can exceed 30 deg when large elevator
    and aileron commands add up; the aerodynamics only uses delta_e, delta_a.
    Throttle: clipped to [0, 1], then limited by the motor torque limit
      (see PROPULSION); output fcs/throttle-pos-norm[0].
    Steering: JSBSim computes the wheel angle from fcs/steer-cmd-norm before
    the channels run, so steering lags the rudder command by one time step.
  -->
  <flight_control name="x8-fcs">

    <!-- landsim model-error input (see the Throttle channel): 1.0 = the motor of Engines/x8_motor.xml -->
    <property value="1.0"> fcs/motor-power-scale </property>

    <channel name="Pitch">
      <summer name="fcs/pitch-cmd-sum-norm">
        <input> fcs/elevator-cmd-norm </input>
        <input> fcs/pitch-trim-cmd-norm </input>
        <clipto>
          <min> -1.0 </min>
          <max> 1.0 </max>
        </clipto>
      </summer>
      <pure_gain name="fcs/elevator-cmd-rad">
        <input> fcs/pitch-cmd-sum-norm </input>
        <gain> 0.5236 </gain>
      </pure_gain>
      <actuator name="fcs/elevator-actuator">
        <input> fcs/elevator-cmd-rad </input>
        <lag> 32.0 </lag>
        <rate_limit> 3.49 </rate_limit>
        <clipto>
          <min> -0.5236 </min>
          <max> 0.5236 </max>
        </clipto>
        <output> fcs/elevator-pos-rad </output>
      </actuator>
    </channel>

    <channel name="Roll">
      <summer name="fcs/roll-cmd-sum-norm">
        <input> fcs/aileron-cmd-norm </input>
        <input> fcs/roll-trim-cmd-norm </input>
        <clipto>
          <min> -1.0 </min>
          <max> 1.0 </max>
        </clipto>
      </summer>
      <pure_gain name="fcs/aileron-cmd-rad">
        <input> fcs/roll-cmd-sum-norm </input>
        <gain> 0.5236 </gain>
      </pure_gain>
      <actuator name="fcs/aileron-actuator">
        <input> fcs/aileron-cmd-rad </input>
        <lag> 32.0 </lag>
        <rate_limit> 3.49 </rate_limit>
        <clipto>
          <min> -0.5236 </min>
          <max> 0.5236 </max>
        </clipto>
        <output> fcs/aileron-pos-rad </output>
      </actuator>
    </channel>

    <channel name="Elevons">
      <summer name="fcs/left-elevon-pos-rad">
        <input> fcs/elevator-pos-rad </input>
        <input> fcs/aileron-pos-rad </input>
      </summer>
      <summer name="fcs/right-elevon-pos-rad">
        <input> fcs/elevator-pos-rad </input>
        <input> -fcs/aileron-pos-rad </input>
      </summer>
    </channel>

    <channel name="Steering">
      <summer name="fcs/steer-cmd-sum-norm">
        <input> fcs/rudder-cmd-norm </input>
        <input> fcs/yaw-trim-cmd-norm </input>
        <clipto>
          <min> -1.0 </min>
          <max> 1.0 </max>
        </clipto>
        <output> fcs/steer-cmd-norm </output>
      </summer>
    </channel>

    <channel name="Throttle">
      <pure_gain name="fcs/throttle-clipped-norm">
        <input> fcs/throttle-cmd-norm[0] </input>
        <gain> 1.0 </gain>
        <clipto>
          <min> 0.0 </min>
          <max> 1.0 </max>
        </clipto>
      </pure_gain>
      <!-- Motor torque limit Q_max = 1.0 N m (4S ~800 KV outrunner: Kt =
           60/(2 pi 800) = 0.0119 N m/A, so ~84 A, the burst rating of the
           80 A ESC class used on X8 builds): the power fraction available is
           Q_max omega / P_max = 1.0 * (2 pi / 60) / 600 = 1.7453e-4 per RPM
           (full power above 5730 RPM), with a floor 1.67e-5 =
           Q_max * 0.01 / P_max that lets the propeller start from rest
           (JSBSim divides power by max(omega, 0.01 rad/s)). -->
      <fcs_function name="fcs/motor-torque-limit-norm">
        <function>
          <max>
            <value> 1.67e-5 </value>
            <product>
              <value> 1.7453e-4 </value>
              <property> propulsion/engine/propeller-rpm </property>
            </product>
          </max>
        </function>
      </fcs_function>
      <!-- landsim model-error input fcs/motor-power-scale (scenario
           [airframe] motor_power_scale, written by landsim's dynamics before
           the trim; declared at the top of this block): multiplies the
           delivered power fraction, so the motor's 600 W and its torque limit
           scale together (a weaker or stronger power train: battery, motor,
           ESC). fcs/throttle-pos-norm[0] is then the fraction of the nominal
           600 W (up to the scale, above 1 for a scale above 1); JSBSim's
           electric engine delivers 600 W times it. At 1.0 the product is the
           min() itself, to the last bit. -->
      <fcs_function name="fcs/throttle-motor-norm">
        <function>
          <product>
            <min>
              <property> fcs/throttle-clipped-norm </property>
              <property> fcs/motor-torque-limit-norm </property>
            </min>
            <property> fcs/motor-power-scale </property>
          </product>
        </function>
        <output> fcs/throttle-pos-norm[0] </output>
      </fcs_function>
    </channel>

  </flight_control>

  <!--
    AERODYNAMICS
    Gryte 2018 companion-simulator set, as used by forces.m of that simulator:
      C_L = C_L(alpha) + C_L_q q c/(2V) + C_L_de de
      C_D = C_D_0 + C_D_a1 a + C_D_a2 a^2 + C_D_b1 b + C_D_b2 b^2 + C_D_de de^2
      C_m = C_m_0 + C_m_a a + C_m_q q c/(2V) + C_m_de de
      C_Y, C_l, C_n = sums of beta, p b/(2V), r b/(2V) and da terms
    with alpha, beta, de, da in rad; rates relative to the air
    (velocities/[pqr]-aero-rad_sec) made non-dimensional with aero/ci2vel =
    c/(2V) and aero/bi2vel = b/(2V). Forces in wind axes (LIFT, DRAG, SIDE),
    moments about the CG (AERORP = CG).
    Values: Gryte 2018 with the companion simulator's documented changes
    C_m_alpha = -0.4629, C_m_0 = 0.02275, C_m_delta_e = -0.2292 (fitted to
    flight experience), C_n_r = 6 x XFLR5 value = -0.072 (winglet yaw
    damping), C_l_0 = C_n_0 = C_Y_0 = 0 (symmetry). C_D_q = 0 (Gryte) is left
    out. No rudder terms (no rudder).
    C_D_delta_e: multiplies de^2 here, as in the companion simulator's
    forces.m. (fcat multiplies |de|; a term linear in de would give negative
    drag for trailing-edge-up elevon, which is not physical.) The drag of a
    symmetric elevon deflection is even in de and near-quadratic at small
    deflection, and de^2 is what the published parameter set was flown with.
    C_D_beta1 * beta is kept as published (it is small: 0.0006 at 6 deg).

    landsim addition, stall: Gryte's model is linear in alpha (fitted in the
    attached-flow range). Here C_L(alpha) is a table that is exactly Gryte's
    line C_L_0 + C_L_alpha alpha from -8 to +10 deg, rounds over to
    C_L_max = 0.95 at 14 deg, then drops (0.75 at 20 deg) and goes over to
    flat-plate values at large alpha; negative stall at -12 deg (C_L -0.595).
    Drag: Gryte's quadratic is used with alpha clamped to +-15 deg, plus a
    post-stall increment that grows to flat-plate drag (C_D ~ 1.3 at 90 deg).
    Pitching moment stays Gryte's linear C_m(alpha): a benign, nose-down
    stall with no deep-stall trim point; lateral derivatives are kept
    constant past the stall (no data).
    Choice of C_L_max / stall alpha: no authoritative flight-test stall speed,
    C_L_max or glide ratio for the X8 was found in the sources available to
    this project. The published data found are NTNU's clean-wing CFD tables
    in fcat (long_coeff_data.py): lift linear to ~10 deg, C_L = 0.734 at 10,
    0.951 at 15, C_L_max = 0.987 at 17 deg, falling at 18 deg; their L/D
    peaks at ~17 at 6 deg (CFD, no propeller or protuberances). RANS CFD
    tends to over-predict C_L_max and stall angle at these Reynolds numbers,
    so the table stalls 3 deg earlier and lower (0.95 at 14 deg: +0.16 above
    Gryte's C_L at 10 deg, where the CFD curve gains +0.25 to its peak).
    Result at 4.114 kg, sea level (measured with JSBSim, see
    aircraft/README.md and tests/test_aircraft.py): 1 g stall 9.6 m/s on
    C_L_max = 0.95, 10.2 m/s trimmed (the trim elevator, -20 deg, costs
    C_L_delta_e |de| ~ 0.1); approach speed 13 m/s (1.27 x trimmed stall);
    airframe L/D max 11.9 at 14.5 m/s (trimmed); power-off glide with the
    propeller windmilling ~10.4 at 13.5 m/s.
  -->
  <aerodynamics>

    <!-- landsim addition, model-error inputs (scenario [airframe] lift_scale,
         drag_scale, pitch_moment_offset; landsim's dynamics writes them before
         the trim). Declared here so that JSBSim creates them with these values,
         which leave the published model unchanged:
           aero/lift-scale           multiplies every lift term (C_L_alpha with
                                     the stall table, C_L_q, C_L_delta_e), so
                                     C_L_max and the lift slope scale together;
           aero/drag-scale           multiplies every drag term (the polar, the
                                     post-stall increment, C_D_beta, C_D_delta_e);
           aero/pitch-moment-offset  is added to C_m (function Cm_offset, the
                                     last term of the PITCH axis), like an error
                                     in C_m_0 or in the elevon rigging.
         A value multiplied by 1.0 or increased by 0.0 is unchanged to the last
         bit, so with these defaults the aircraft flies exactly as before. -->
    <property value="1.0"> aero/lift-scale </property>
    <property value="1.0"> aero/drag-scale </property>
    <property value="0.0"> aero/pitch-moment-offset </property>

    <!-- landsim addition, large sideslip: Gryte's lateral terms are linear in
         beta, fitted at small sideslip. On the ground in a crosswind the
         sideslip reaches 60-90 deg as the aircraft slows, where the linear
         terms give unbounded roll and side force. Every beta term below uses
         beta_b = sin(beta) cos(beta) instead: equal to beta to within 5 % up
         to 15 deg (the published model), largest at 45 deg, zero at 90 deg
         (flow along the span). -->
    <function name="aero/beta-bounded-rad">
      <description>sin(beta) cos(beta) = 0.5 sin(2 beta): beta bounded for large sideslip</description>
      <product>
        <value>0.5</value>
        <sin>
          <product>
            <value>2.0</value>
            <property>aero/beta-rad</property>
          </product>
        </sin>
      </product>
    </function>

    <!-- landsim addition, flow along the span: the longitudinal terms (lift,
         drag, pitch) act on the chordwise component of the flow, with dynamic
         pressure qbar cos^2(beta) (simple sweep theory). At small sideslip this
         is the published model (1 % less at 6 deg); with the wind across a slow
         or stopped aircraft on the ground, JSBSim's alpha = atan2(w, u) is
         undefined as u goes to 0, and without this factor the stall table
         would turn gust noise into large forces. -->
    <function name="aero/qbar-chord-psf">
      <description>qbar cos^2(beta): dynamic pressure of the chordwise flow</description>
      <product>
        <property>aero/qbar-psf</property>
        <pow>
          <cos>
            <property>aero/beta-rad</property>
          </cos>
          <value>2.0</value>
        </pow>
      </product>
    </function>

    <!-- Alpha at C_L_max of the stall model below. JSBSim uses it for its
         stall warning systems/stall-warn-norm (rises from 0 at 0.85 x 14 =
         11.9 deg) and as the alpha bracket of its trim routine, which with
         the default bracket (-5..20 deg) evaluates post-stall lift and
         refuses to trim below ~10.8 m/s; with this one it trims down to
         10.2 m/s. -->
    <alphalimits unit="DEG">
      <min> -12.0 </min>
      <max> 14.0 </max>
    </alphalimits>

    <axis name="LIFT">
      <function name="aero/force/CL_alpha">
        <description>Lift due to alpha: Gryte line C_L_0 + C_L_alpha alpha (0.08674 + 4.0203 alpha) for -8..10 deg, landsim stall model outside, times aero/lift-scale</description>
        <product>
          <property>aero/qbar-chord-psf</property>
          <property>metrics/Sw-sqft</property>
          <table>
            <independentVar lookup="row">aero/alpha-deg</independentVar>
            <tableData>
              -90.0   0.000
              -60.0  -0.600
              -45.0  -0.720
              -30.0  -0.620
              -20.0  -0.520
              -16.0  -0.540
              -14.0  -0.575
              -12.0  -0.595
              -11.0  -0.585
              -10.0  -0.560
               -8.0  -0.47462
               10.0   0.78841
               11.0   0.850
               12.0   0.900
               13.0   0.935
               14.0   0.950
               15.0   0.945
               16.0   0.920
               17.0   0.875
               18.0   0.825
               20.0   0.750
               24.0   0.700
               30.0   0.750
               40.0   0.840
               45.0   0.850
               50.0   0.820
               60.0   0.680
               75.0   0.380
               90.0   0.000
            </tableData>
          </table>
          <property>aero/lift-scale</property>
        </product>
      </function>
      <function name="aero/force/CL_q">
        <description>Lift due to pitch rate: C_L_q = 3.87 (Gryte), times aero/lift-scale</description>
        <product>
          <property>aero/qbar-chord-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>aero/ci2vel</property>
          <property>velocities/q-aero-rad_sec</property>
          <value>3.87</value>
          <property>aero/lift-scale</property>
        </product>
      </function>
      <function name="aero/force/CL_de">
        <description>Lift due to virtual elevator: C_L_delta_e = 0.2781 (Gryte), times aero/lift-scale</description>
        <product>
          <property>aero/qbar-chord-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>fcs/elevator-pos-rad</property>
          <value>0.2781</value>
          <property>aero/lift-scale</property>
        </product>
      </function>
    </axis>

    <axis name="DRAG">
      <function name="aero/force/CD_alpha">
        <description>Drag polar C_D_0 + C_D_a1 a + C_D_a2 a^2 = 0.0197 + 0.07909 a + 1.05547 a^2 (Gryte), alpha clamped to +-15 deg (0.2618 rad), times aero/drag-scale</description>
        <product>
          <property>aero/qbar-chord-psf</property>
          <property>metrics/Sw-sqft</property>
          <sum>
            <value>0.0197</value>
            <product>
              <value>0.07909</value>
              <max>
                <min>
                  <property>aero/alpha-rad</property>
                  <value>0.2618</value>
                </min>
                <value>-0.2618</value>
              </max>
            </product>
            <product>
              <value>1.05547</value>
              <pow>
                <max>
                  <min>
                    <property>aero/alpha-rad</property>
                    <value>0.2618</value>
                  </min>
                  <value>-0.2618</value>
                </max>
                <value>2.0</value>
              </pow>
            </product>
          </sum>
          <property>aero/drag-scale</property>
        </product>
      </function>
      <function name="aero/force/CD_stall">
        <description>landsim post-stall drag increment (zero inside -12..14 deg), up to flat-plate drag, times aero/drag-scale</description>
        <product>
          <property>aero/qbar-chord-psf</property>
          <property>metrics/Sw-sqft</property>
          <table>
            <independentVar lookup="row">aero/alpha-deg</independentVar>
            <tableData>
              -90.0   1.200
              -60.0   0.950
              -45.0   0.650
              -30.0   0.300
              -20.0   0.090
              -16.0   0.020
              -14.0   0.005
              -12.0   0.000
               14.0   0.000
               15.0   0.005
               16.0   0.020
               18.0   0.060
               20.0   0.110
               25.0   0.220
               30.0   0.340
               40.0   0.580
               50.0   0.820
               60.0   1.000
               75.0   1.150
               90.0   1.180
            </tableData>
          </table>
          <property>aero/drag-scale</property>
        </product>
      </function>
      <function name="aero/force/CD_beta">
        <description>Drag due to sideslip: C_D_beta1 b + C_D_beta2 b^2 = -0.005843 b + 0.14781 b^2 (Gryte), times aero/drag-scale</description>
        <product>
          <property>aero/qbar-chord-psf</property>
          <property>metrics/Sw-sqft</property>
          <sum>
            <product>
              <value>-0.005843</value>
              <property>aero/beta-bounded-rad</property>
            </product>
            <product>
              <value>0.14781</value>
              <pow>
                <property>aero/beta-bounded-rad</property>
                <value>2.0</value>
              </pow>
            </product>
          </sum>
          <property>aero/drag-scale</property>
        </product>
      </function>
      <function name="aero/force/CD_de">
        <description>Drag due to virtual elevator: C_D_delta_e de^2 = 0.06335 de^2 (Gryte value, de^2 as in the companion simulator), times aero/drag-scale</description>
        <product>
          <property>aero/qbar-chord-psf</property>
          <property>metrics/Sw-sqft</property>
          <value>0.06335</value>
          <pow>
            <property>fcs/elevator-pos-rad</property>
            <value>2.0</value>
          </pow>
          <property>aero/drag-scale</property>
        </product>
      </function>
    </axis>

    <axis name="SIDE">
      <function name="aero/force/CY_beta">
        <description>Side force due to sideslip: C_Y_beta = -0.22387 (Gryte)</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>aero/beta-bounded-rad</property>
          <value>-0.22387</value>
        </product>
      </function>
      <function name="aero/force/CY_p">
        <description>Side force due to roll rate: C_Y_p = -0.13736 (Gryte)</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>aero/bi2vel</property>
          <property>velocities/p-aero-rad_sec</property>
          <value>-0.13736</value>
        </product>
      </function>
      <function name="aero/force/CY_r">
        <description>Side force due to yaw rate: C_Y_r = 0.08387 (Gryte)</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>aero/bi2vel</property>
          <property>velocities/r-aero-rad_sec</property>
          <value>0.08387</value>
        </product>
      </function>
      <function name="aero/force/CY_da">
        <description>Side force due to virtual aileron: C_Y_delta_a = 0.04328 (Gryte)</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>fcs/aileron-pos-rad</property>
          <value>0.04328</value>
        </product>
      </function>
    </axis>

    <axis name="ROLL">
      <function name="aero/moment/Cl_beta">
        <description>Roll due to sideslip: C_l_beta = -0.08490 (Gryte)</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/bw-ft</property>
          <property>aero/beta-bounded-rad</property>
          <value>-0.08490</value>
        </product>
      </function>
      <function name="aero/moment/Cl_p">
        <description>Roll damping: C_l_p = -0.40420 (Gryte)</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/bw-ft</property>
          <property>aero/bi2vel</property>
          <property>velocities/p-aero-rad_sec</property>
          <value>-0.40420</value>
        </product>
      </function>
      <function name="aero/moment/Cl_r">
        <description>Roll due to yaw rate: C_l_r = 0.05552 (Gryte)</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/bw-ft</property>
          <property>aero/bi2vel</property>
          <property>velocities/r-aero-rad_sec</property>
          <value>0.05552</value>
        </product>
      </function>
      <function name="aero/moment/Cl_da">
        <description>Roll due to virtual aileron: C_l_delta_a = 0.12019 (Gryte)</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/bw-ft</property>
          <property>fcs/aileron-pos-rad</property>
          <value>0.12019</value>
        </product>
      </function>
    </axis>

    <axis name="PITCH">
      <function name="aero/moment/Cm_0">
        <description>Pitching moment at zero alpha: C_m_0 = 0.02275 (Gryte simulator)</description>
        <product>
          <property>aero/qbar-chord-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/cbarw-ft</property>
          <value>0.02275</value>
        </product>
      </function>
      <function name="aero/moment/Cm_alpha">
        <description>Static stability: C_m_alpha = -0.4629 (Gryte simulator), linear at all alpha</description>
        <product>
          <property>aero/qbar-chord-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/cbarw-ft</property>
          <property>aero/alpha-rad</property>
          <value>-0.4629</value>
        </product>
      </function>
      <function name="aero/moment/Cm_q">
        <description>Pitch damping: C_m_q = -1.30124 (Gryte)</description>
        <product>
          <property>aero/qbar-chord-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/cbarw-ft</property>
          <property>aero/ci2vel</property>
          <property>velocities/q-aero-rad_sec</property>
          <value>-1.30124</value>
        </product>
      </function>
      <function name="aero/moment/Cm_de">
        <description>Pitch due to virtual elevator: C_m_delta_e = -0.2292 (Gryte simulator)</description>
        <product>
          <property>aero/qbar-chord-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/cbarw-ft</property>
          <property>fcs/elevator-pos-rad</property>
          <value>-0.2292</value>
        </product>
      </function>
      <function name="aero/moment/Cm_offset">
        <description>landsim model-error input: aero/pitch-moment-offset added to C_m (0 = the published model)</description>
        <product>
          <property>aero/qbar-chord-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/cbarw-ft</property>
          <property>aero/pitch-moment-offset</property>
        </product>
      </function>
    </axis>

    <axis name="YAW">
      <function name="aero/moment/Cn_beta">
        <description>Weathercock stability: C_n_beta = 0.0283 (Gryte)</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/bw-ft</property>
          <property>aero/beta-bounded-rad</property>
          <value>0.0283</value>
        </product>
      </function>
      <function name="aero/moment/Cn_p">
        <description>Yaw due to roll rate: C_n_p = 0.004366 (Gryte)</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/bw-ft</property>
          <property>aero/bi2vel</property>
          <property>velocities/p-aero-rad_sec</property>
          <value>0.004366</value>
        </product>
      </function>
      <function name="aero/moment/Cn_r">
        <description>Yaw damping: C_n_r = -0.072 (Gryte XFLR5 value x 6, companion simulator)</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/bw-ft</property>
          <property>aero/bi2vel</property>
          <property>velocities/r-aero-rad_sec</property>
          <value>-0.072</value>
        </product>
      </function>
      <function name="aero/moment/Cn_da">
        <description>Yaw due to virtual aileron: C_n_delta_a = -0.00339 (Gryte)</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/bw-ft</property>
          <property>fcs/aileron-pos-rad</property>
          <value>-0.00339</value>
        </product>
      </function>
    </axis>

  </aerodynamics>

</fdm_config>
