model SubsetOscillator
  "Damped linear oscillator in implicit form mass*der(v) = -k2*x - damping*v, with a dependent parameter k2 = 2*k and a start value taken from a parameter"
  parameter Real mass(unit = "kg") = 2.0 "Oscillating mass";
  parameter Real k(unit = "N/m") = 4.0 "Half of the spring stiffness (the free parameter)";
  parameter Real k2(unit = "N/m") = 2*k "Spring stiffness, dependent parameter 2*k";
  parameter Real damping(unit = "N.s/m") = 0.4 "Viscous damping coefficient";
  parameter Real x_start(unit = "m") = 0.3 "Initial position";
  Real x(unit = "m", start = x_start, fixed = true) "Position";
  Real v(unit = "m/s", start = -0.5, fixed = true) "Velocity";
equation
  der(x) = v;
  mass*der(v) = -k2*x - damping*v;
end SubsetOscillator;
