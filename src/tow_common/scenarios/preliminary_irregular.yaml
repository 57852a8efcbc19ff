# The preliminary tow of the paper (section III, `preliminary`) in an irregular sea instead of
# Table 2's sinusoids: a JONSWAP sea of the Hs ~2 m class for a small vessel (not in the paper).
# Every value is traced to the paper (Table 1, section III), a cited reference, or marked ASSUMPTION.
/**:
  ros__parameters:
    sheave:
      offset: [-5.5, 0.0, 2.5]          # Table 1: 5.5 m behind and 2.5 m above the ship CG (base_link)
      height_above_waterline: 2.5       # ASSUMPTION: CG at the still waterline (paper gives only CG offset)
    motion:
      type: spectrum                    # irregular sea: JONSWAP through the vessel's response operators
      seed: 0                           # wave phases and frequencies (results: seeds 0-2, -p motion.seed:=N)
      spectrum:
        significant_height: 2.0         # ASSUMPTION: upper "moderate" sea, WMO sea state 4 (1.25-2.5 m)
        peak_period: 7.0                # Pierson-Moskowitz fully developed sea for Hs 2 m: Hs = 0.21 U^2/g
                                        # gives U = 9.7 m/s, wp = 0.877 g/U gives Tp = 7.0 s (DNV-RP-C205 3.5.5)
        gamma: 3.3                      # JONSWAP mean peak enhancement (Hasselmann et al. 1973; DNV-RP-C205)
        heading_deg: 150.0              # ASSUMPTION: bow-quartering seas, so that roll is excited as in Table 2
        ship_speed: 3.0                 # Table 1: the tow speed (encounter frequency), = flow.speed
        components: 256                 # the generator's default
      vessel:                           # ASSUMPTION: a 25 m research vessel, the generator's defaults
        length: 25.0                    # (docs/ship-motion.md); the paper's vessel is "small" (section III)
        beam: 7.0
        draft: 2.0
        heave_period: 3.5
        heave_damping: 0.3
        pitch_period: 3.5
        pitch_damping: 0.3
        roll_period: 6.0
        roll_damping: 0.1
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
    winch:
      model: ideal                      # section III: "does not account for any delays or dynamics
                                        # associated with the winch itself" (see preliminary_winch)
    compensator:
      nominal_tow_angle_deg: 30.7       # the settled top angle of this tow (tow batch preliminary: steady)
      angle_estimator: shift            # the rigorous laws: theta0 until the line's slow mean angle leaves it
                                        # by > compensator.angle_shift_deg (1 deg); in this sea the measured
                                        # angle makes them worse than Simplified in 4 of 5 seas
                                        # (docs/results.md); -p ...:=measured for the paper's
