# The preliminary tow of the paper (section III, `preliminary`: Table 2 motion, ideal winch) with the
# tow speed changing mid-run (not in the paper): the nominal angle of the simplified laws, the
# settled angle at the first speed, is wrong after the change; the rigorous laws measure the angle.
# Every value is traced to the paper (Table 1, Table 2, section III) or marked ASSUMPTION.
# Analyse the new steady tow: tow batch preliminary_speed_change --duration 300 --settle 150.
/**:
  ros__parameters:
    sheave:
      offset: [-5.5, 0.0, 2.5]          # Table 1: 5.5 m behind and 2.5 m above the ship CG (base_link)
      height_above_waterline: 2.5       # ASSUMPTION: CG at the still waterline (paper gives only CG offset)
    motion:
      type: sinusoid                    # section III: simple sinusoidal motion, Table 2
      surge: {amplitude: 0.25, frequency: 0.5}     # Table 2, m and Hz
      heave: {amplitude: 0.50, frequency: 0.7}     # Table 2
      sway: {amplitude: 0.0, frequency: 0.0}       # section I: sway neglected
      roll: {amplitude_deg: 7.5, frequency: 0.6}   # Table 2
      pitch: {amplitude_deg: 2.5, frequency: 0.5}  # Table 2
      yaw: {amplitude_deg: 0.0, frequency: 0.0}    # section I: yaw neglected
    cable:
      length: 40.0                      # Table 1, m
      links: 20                         # section III: twenty links
      diameter: 0.012                   # Table 1: radius 0.006 m
      density: 7850.0                   # Table 1, kg/m^3 (steel)
      cd_normal: 1.0                    # Table 1: tow line drag coefficient 1.00
      cd_tangential: 0.01               # ASSUMPTION: typical for stranded wire (paper applies one Cd per axis)
      added_mass: 1.0                   # ASSUMPTION: potential-flow value for a circular cylinder
      joint_stiffness: 0.0              # section III: no cable stiffness in the preliminary model
      joint_damping: 0.0
    body:
      shape: cylinder
      mass: 192.0                       # Table 1, kg
      length: 2.36                      # Table 1, m
      diameter: 0.25                    # ASSUMPTION: not given; 0.25 m gives a 0.116 m^3 hull
      volume: 0.1158                    # ASSUMPTION: pi/4 * 0.25^2 * 2.36 m^3
      cd: 0.05                          # Table 1: frontal drag coefficient
      added_mass: 0.1                   # ASSUMPTION: axial added-mass coefficient of a slender body
    flow:
      speed: 3.0                        # Table 1: nominal tow speed, m/s
      speed_change:                     # ASSUMPTION: the ship slows from 5.8 to 4.9 kn
        time: 20.0                      # s, after the start-up
        speed: 2.5                      # m/s; the static tow at 2.5 m/s: top angle 38.2 deg (30.7 at 3 m/s)
        ramp: 30.0                      # s: 0.017 m/s^2, a gentle deceleration for a small vessel
    winch:
      model: ideal                      # section III: "does not account for any delays or dynamics
                                        # associated with the winch itself" (see preliminary_winch)
    compensator:
      nominal_tow_angle_deg: 30.7       # the settled top angle at the first speed (as in preliminary)
      angle_estimator: shift            # the rigorous laws: theta0 until the slow mean of the measured angle
                                        # leaves it by > compensator.angle_shift_deg (1 deg), then that mean
                                        # (docs/compensation-laws.md); -p ...:=measured for the paper's
