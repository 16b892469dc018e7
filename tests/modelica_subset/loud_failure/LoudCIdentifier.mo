model LoudCIdentifier
  "A parameter named c, which clashes with the C name of the FMU instance in rumoca's generated code"
  parameter Real c(unit = "1/s") = 2 "Decay rate";
  Real x(unit = "1", start = 0.5, fixed = true) "State";
equation
  der(x) = -c*x;
end LoudCIdentifier;
