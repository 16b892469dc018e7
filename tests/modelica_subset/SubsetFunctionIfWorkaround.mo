model SubsetFunctionIfWorkaround
  "The workaround for rumoca's frozen function branch: the call defines a local algebraic variable that the derivative reads, and the output is an alias of it"
  Real x1(unit = "1", start = 1, fixed = true) "State driven by branch (if-expression)";
  Real x2(unit = "1", start = 1, fixed = true) "State driven by branchStatement (if-statement)";
  Real a1(unit = "1/s") "branch(x1), local";
  Real a2(unit = "1/s") "branchStatement(x2), local";
  output Real o1(unit = "1/s") "Alias of a1";
  output Real o2(unit = "1/s") "Alias of a2";
equation
  a1 = SubsetFunctionLib.branch(x1);
  a2 = SubsetFunctionLib.branchStatement(x2);
  o1 = a1;
  o2 = a2;
  der(x1) = -a1;
  der(x2) = -a2;
end SubsetFunctionIfWorkaround;
