"""One vocabulary for coordinates and motors, used by every part of the stack.

Motor names are the coordinates the four motors drive, in ``BipedModel.actuation``
column order; the same names travel in ``EffortCommand.name`` on the ROS topics, key
the torques of walk reports, TOPT inputs and NMPC. A hip motor acts between torso and
femur j; a knee motor between femur j and tibia j.
"""

#: Motor names, in actuation column order (leg 1 hip, leg 1 knee, leg 2 hip, leg 2 knee).
MOTOR_NAMES = ("leg1_hip", "leg1_knee", "leg2_hip", "leg2_knee")
