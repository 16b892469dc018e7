model LoudTimeInAlgebraic
  "time in an algebraic equation: rumoca 0.9.13's C template fails on it ('Binary expression missing lhs/rhs'); in a derivative equation it compiles. RoverPlant's actuator faults use a clock state der(fault_clock) = 1 instead"
  parameter Real t_on(unit = "s") = 0.3 "Switch time";
  Real x(unit = "1", start = 0, fixed = true) "State";
  Real rate(unit = "1/s") "Rate, switched at t_on";
equation
  rate = noEvent(if time >= t_on then 2 else 1);
  der(x) = 1.0*rate;
end LoudTimeInAlgebraic;
