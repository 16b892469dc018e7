model SubsetArrays
  "Arrays sized by a parameter: matrix-vector product der(x) = -A*x + b, for-loop equations, sum, fill, an array comprehension, and array start values computed from an array parameter."
  parameter Integer n = 3 "Array size";
  parameter Real A[n, n](each unit = "1/s") = {{1.0, 0.5, 0.0}, {0.2, 2.0, 0.3}, {0.0, 0.4, 0.5}}
    "Coupling matrix of der(x) = -A*x + b";
  parameter Real b[n](each unit = "1/s") = {0.1*i for i in 1:n} "Constant forcing, an array comprehension";
  parameter Real decay[n](each unit = "1/s") = fill(0.7, n) "Decay rates of z, filled";
  parameter Real x0[n](each unit = "1") = {0.5, 0.25, 0.125} "Half of the initial x";
  Real x[n](each unit = "1", start = {2*x0[1], 2*x0[2], 2*x0[3]}, each fixed = true)
    "Linear system state, starting at 2*x0";
  Real z[n](each unit = "1", each start = 0.0, each fixed = true) "Filtered i*x[i], one for-loop equation each";
  Real total(unit = "1") "sum(x) + sum(z)";
equation
  der(x) = -A*x + b;
  for i in 1:n loop
    der(z[i]) = -decay[i]*z[i] + i*x[i];
  end for;
  total = sum(x) + sum(z);
end SubsetArrays;
