model WrongFunctionIfInDer
  "rumoca 0.9.13 freezes the if-branch of a function called directly in a der() equation (silently wrong)"
  Real x1(unit = "1", start = 1, fixed = true) "State driven by branch (if-expression)";
  Real x2(unit = "1", start = 1, fixed = true) "State driven by branchStatement (if-statement)";
equation
  der(x1) = -SubsetFunctionLib.branch(x1);
  der(x2) = -SubsetFunctionLib.branchStatement(x2);
end WrongFunctionIfInDer;
