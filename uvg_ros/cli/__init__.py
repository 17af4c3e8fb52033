"""``uvg-ros``: the command line. ``main`` holds the parser and the passive, run and
analyze commands; ``walk`` the torso and walk commands; ``topt`` the TOPT command;
``benchmark`` the benchmark and report commands; ``arguments`` the options they share."""
