model LoudEndSubscript
  "Subscript end (x[end]), which rumoca 0.9.13 cannot lower"
  Real x[3](each unit = "1", each start = 0.5, each fixed = true) "States";
  Real last(unit = "1") "x[end]";
equation
  der(x) = -x;
  last = x[end];
end LoudEndSubscript;
