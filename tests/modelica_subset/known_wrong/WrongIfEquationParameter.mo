model WrongIfEquationParameter
  "An if-equation on an Integer parameter: rumoca 0.9.13 selects the branch of the default value, a value set before initialization is ignored (silently wrong)"
  parameter Integer mode = 1 "1: rate 1, otherwise rate slow";
  parameter Real slow(unit = "1/s") = 0.2 "Rate of the other mode";
  Real x(unit = "1", start = 1, fixed = true) "State";
equation
  if mode == 1 then
    der(x) = -x;
  else
    der(x) = -slow*x;
  end if;
end WrongIfEquationParameter;
