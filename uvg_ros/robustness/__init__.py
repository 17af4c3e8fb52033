"""Robustness trials: each controller walks on the true design while one disturbance
family acts (pushes, model error, sensing, motor limits and lag), over a grid of
magnitudes and seeded trials, on Dask. ``families`` says what each family does,
``trial`` runs one walk and judges it, ``sweep`` runs the grid, resumable."""
