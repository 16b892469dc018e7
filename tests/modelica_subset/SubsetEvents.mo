model SubsetEvents
  "Oscillator with a stiffness that differs on the two sides of x = 0, through the event-generating if-expression y = if x > 0 then x else -x"
  parameter Real k(unit = "N/m") = 1.0 "Linear stiffness";
  parameter Real k_abs(unit = "N/m") = 0.5 "Stiffness of the term in abs(x)";
  Real x(unit = "m", start = 1.0, fixed = true) "Position";
  Real v(unit = "m/s", start = 0.0, fixed = true) "Velocity";
  output Real y(unit = "m") "abs(x) by an event-generating relation";
equation
  y = if x > 0 then x else -x;
  der(x) = v;
  der(v) = -k*x - k_abs*y;
end SubsetEvents;
