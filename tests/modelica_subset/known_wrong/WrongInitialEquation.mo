model WrongInitialEquation
  "An initial equation x = 2: rumoca 0.9.13 ignores it and starts x at 0 (silently wrong)"
  parameter Real rate(unit = "1/s") = 1.0 "Decay rate";
  Real x(unit = "1") "State, initialised by the initial equation";
initial equation
  x = 2;
equation
  der(x) = -rate*x;
end WrongInitialEquation;
