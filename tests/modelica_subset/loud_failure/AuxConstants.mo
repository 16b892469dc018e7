package AuxConstants
  "A shared package copied next to every loud-failure model, sorted before it, so that an error message naming the first file of the directory names the wrong file"
  constant Real half(unit = "1") = 0.5 "One half";
end AuxConstants;
