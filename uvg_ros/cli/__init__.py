"""``uvg-ros``: the command line. ``main`` holds the parser and the passive, run and
analyze commands; ``walk`` the torso and walk commands; ``topt`` the TOPT command."""
