"""The safety filter: (scene, assessment, time) -> an action envelope; no gymnasium import.

``contracts`` (the doors between the rooms), ``params`` (the filter's parameters), ``tracks``
(object permanence), ``kinematics`` (who is in, entering or crossing the ego's path),
``modes`` (the paper's mode selection), ``rules`` (the envelope's rules, applied in order),
``deciders`` (the CRI decider, the kinematic floor), ``rule_shield`` (the rule-based comparison
shield) and ``apply`` (an envelope applied to an action).
"""
