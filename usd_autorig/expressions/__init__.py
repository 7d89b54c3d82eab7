"""
expressions
-----------

Expression recipes (muscle activations and jaw, lid and eye controls), the shape names and
their aliases, the face controls found on a head, and the actuator fields muscles drive.
"""
