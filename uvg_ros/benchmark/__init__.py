"""Algorithm 1 of the paper: UVG against TOPT+NMPC across walking speeds.

``settings`` the sweep's settings; ``points`` one point of each kind (a UVG walk at a*,
a TOPT solve plus NMPC walk at a speed), run by a worker, returning a plain-data row;
``sweep`` the procedure (the a* grid from the passive scan, the speed grid, the TOPT
seeding of lines 9-13, parallel on Dask, resumable from per-point files).

May import every core subpackage above it (model .. gait); the figures and the report
(``uvg_ros.report``) read its results, not the other way round.
"""
