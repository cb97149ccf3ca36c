# @package reward
# Weights of the reward terms (0 switches a term off); the seed paper's terms are progress,
# gate_potential and the crash/lost terminations.
progress: 1.0                # per metre the distance to the next gate centre shrinks
gate_pass: 2.0               # per gate passed in order
gate_potential: 1.0          # peak penalty on the gate frame
crash: 10.0                  # on collision (gate, ground, rival)
lost: 10.0                   # beyond env.max_distance from the next gate
time: 0.0                    # per second of flight
smoothness: 0.0              # per squared change of the normalised action
potential_margin: 0.5        # m in the gate plane over which the frame penalty fades
potential_depth: 1.0         # m: its scale away from the gate plane
