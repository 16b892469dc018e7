model WrongFunctionIfOutput
  "rumoca 0.9.13 freezes the if-branch of a function whose call defines an output that the derivatives read (silently wrong)"
  Real x1(unit = "1", start = 1, fixed = true) "State driven by branch (if-expression)";
  Real x2(unit = "1", start = 1, fixed = true) "State driven by branchStatement (if-statement)";
  output Real o1(unit = "1/s") "branch(x1), read by der(x1)";
  output Real o2(unit = "1/s") "branchStatement(x2), read by der(x2)";
equation
  o1 = SubsetFunctionLib.branch(x1);
  o2 = SubsetFunctionLib.branchStatement(x2);
  der(x1) = -o1;
  der(x2) = -o2;
end WrongFunctionIfOutput;
