package LoudLoopLib
  "A function whose for-loop index appears in an expression"
  function weightedSum
    "x + 2*x + 3*x by a for loop that reads its index"
    input Real x(unit = "1") "Argument";
    output Real total(unit = "1") "6*x";
  algorithm
    total := 0;
    for i in 1:3 loop
      total := total + i*x;
    end for;
  end weightedSum;
end LoudLoopLib;

model LoudLoopIndexInFunction
  "Calls a function whose for-loop index is used in the loop body (rumoca 0.9.13 fails in code generation)"
  Real x(unit = "1", start = 0.5, fixed = true) "State";
  Real a(unit = "1") "weightedSum(x)";
equation
  a = LoudLoopLib.weightedSum(x);
  der(x) = -a;
end LoudLoopIndexInFunction;
