model SubsetInputOutput
  "First-order lag der(x) = -rate*x + gain*u driven by an input; outputs: the state itself (declared output) and y = x^2 + 3*x"
  parameter Real rate(unit = "1/s") = 1.5 "Decay rate of the lag";
  parameter Real gain(unit = "1/s") = 2.0 "Input gain";
  parameter Real x_start(unit = "1") = 0.2 "Initial state";
  input Real u(unit = "1", start = 0) "Drive input, held constant over each communication step";
  output Real x(unit = "1", start = x_start, fixed = true) "Lag state, declared output";
  output Real y(unit = "1") "Algebraic output x^2 + 3*x";
equation
  der(x) = -rate*x + gain*u;
  y = x^2 + 3*x;
end SubsetInputOutput;
