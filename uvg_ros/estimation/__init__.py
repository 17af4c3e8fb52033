"""What a robot's sensors give (``sensors``) and the state the controllers need from
them (``estimator``), without ROS: encoders on the four motor joints, an IMU on the
torso and a contact switch per foot in, the full state ``(q, dq, stance)`` out."""
