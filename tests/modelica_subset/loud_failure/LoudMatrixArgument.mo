package LoudMatrixLib
  "A function with a matrix argument"
  function element22
    "Element [2, 2] of a 2x2 matrix"
    input Real A[2, 2](each unit = "1") "Matrix";
    output Real value(unit = "1") "A[2, 2]";
  algorithm
    value := A[2, 2];
  end element22;
end LoudMatrixLib;

model LoudMatrixArgument
  "A function with a matrix argument: rumoca 0.9.13 writes A[2, 2] as the C comma expression A[1, 2], which gcc -Wall reports (-Wunused-value), so the build fails"
  parameter Real A[2, 2](each unit = "1/s") = {{1.0, 3.0}, {5.0, 2.0}} "Matrix whose [2, 2] element is the decay rate";
  Real x(unit = "1", start = 1, fixed = true) "State";
  Real rate(unit = "1/s") "element22(A)";
equation
  rate = LoudMatrixLib.element22(A);
  der(x) = -rate*x;
end LoudMatrixArgument;
