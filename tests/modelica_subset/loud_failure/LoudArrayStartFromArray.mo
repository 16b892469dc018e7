model LoudArrayStartFromArray
  "An array start value given as an expression of a whole array parameter, start = 2*x0 (rumoca 0.9.13 fails in code generation; the element-wise form {2*x0[1], 2*x0[2]} works)"
  parameter Real x0[2](each unit = "1") = {0.5, 0.25} "Half of the initial x";
  Real x[2](each unit = "1", start = 2*x0, each fixed = true) "States";
equation
  der(x) = -x;
end LoudArrayStartFromArray;
