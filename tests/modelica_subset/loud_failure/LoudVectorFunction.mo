package LoudVectorLib
  "A function returning a vector"
  function twice
    "The vector {x, 2*x}"
    input Real x(unit = "1") "Argument";
    output Real y[2](each unit = "1") "{x, 2*x}";
  algorithm
    y := {x, 2*x};
  end twice;
end LoudVectorLib;

model LoudVectorFunction
  "Calls a function that returns a vector (not supported by rumoca 0.9.13)"
  Real x(unit = "1", start = 0.5, fixed = true) "State";
  Real a[2](each unit = "1") "twice(x)";
equation
  a = LoudVectorLib.twice(x);
  der(x) = -a[1];
end LoudVectorFunction;
