"""The learner machinery the method plugins share (and the harness's reward-optimal expert
trains with): networks, PS-TRPO, action parameterisations, behavioural cloning, the
adversarial core and its plugin base, maximum-entropy IRL, the calibration searches and the
Krauss calibration base. Plugins in ``methods/`` import from here, never from each other.
"""
