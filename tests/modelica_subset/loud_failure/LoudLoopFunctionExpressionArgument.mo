package LoudLoopArgLib
  "A function with a for loop (the loop index is not read)"
  function powerSum
    "x + x^2 + x^3"
    input Real x(unit = "1") "Base";
    output Real total(unit = "1") "The sum of the powers";
  protected
    Real term(unit = "1") "Current power of x";
  algorithm
    total := 0;
    term := 1;
    for i in 1:3 loop
      term := term*x;
      total := total + term;
    end for;
  end powerSum;
end LoudLoopArgLib;

model LoudLoopFunctionExpressionArgument
  "Calls a function with a for loop on an expression argument (rumoca 0.9.13 crashes in code generation; a plain variable argument works)"
  Real x(unit = "1", start = 0.5, fixed = true) "State";
  Real a(unit = "1") "powerSum(0.5*x)";
equation
  a = LoudLoopArgLib.powerSum(0.5*x);
  der(x) = -a;
end LoudLoopFunctionExpressionArgument;
