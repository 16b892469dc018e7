model SubsetNegativeArrayLiteral
  "Array literals with a negative element, as a parameter value and as a start value: rumoca writes the start as '(-0.5)', which the build reads as -0.5"
  parameter Real rates[2](each unit = "1/s") = {1.0, -0.5} "Growth rates of x (der(x[i]) = rates[i]*x[i])";
  Real x[2](each unit = "1", start = {1.0, -0.25}, each fixed = true) "States";
equation
  der(x) = {rates[1]*x[1], rates[2]*x[2]};
end SubsetNegativeArrayLiteral;
