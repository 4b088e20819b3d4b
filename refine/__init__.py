"""nbar refine: smoothing of planner paths under loop closure (CasADi/Ipopt), dense exact
sampling and timing. Not built yet (issue 3)."""
