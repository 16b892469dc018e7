package RigKinematics
  "The kinked ground profile of package Terrain with the slope tangents passed in: the single-wheel rig evaluates it at every right-hand side"

  /* Terrain.slope and Terrain.height take the slope angles and evaluate
     tan(alpha_i) at every call (six tan per right-hand side of the rig); these
     take tan(alpha_i), parameters of the caller computed once. Same profile,
     same numbers to round-off. */

  function slope
    "Ground slope dz_g/dx = t0 + (t1 - t0)*sigma((x - xk1)/w) + (t2 - t1)*sigma((x - xk2)/w) (as Terrain.slope)"
    input Real xc(unit="m") "Horizontal position";
    input Real t0(unit="1") "tan(alpha_0)";
    input Real t1(unit="1") "tan(alpha_1)";
    input Real t2(unit="1") "tan(alpha_2)";
    input Real xk1(unit="m") "Position of kink 1";
    input Real xk2(unit="m") "Position of kink 2";
    input Real wk(unit="m") "Transition length of each kink";
    output Real s(unit="1") "Slope";
  algorithm
    s := t0 + (t1 - t0)*Terrain.smoothStep((xc - xk1)/wk) + (t2 - t1)*Terrain.smoothStep((xc - xk2)/wk);
  end slope;

  function height
    "Ground height z_g = t0*x + (t1 - t0)*L(x - xk1) + (t2 - t1)*L(x - xk2) (as Terrain.height)"
    input Real xc(unit="m") "Horizontal position";
    input Real t0(unit="1") "tan(alpha_0)";
    input Real t1(unit="1") "tan(alpha_1)";
    input Real t2(unit="1") "tan(alpha_2)";
    input Real xk1(unit="m") "Position of kink 1";
    input Real xk2(unit="m") "Position of kink 2";
    input Real wk(unit="m") "Transition length of each kink";
    output Real zg(unit="m") "Height";
  algorithm
    zg := t0*xc + (t1 - t0)*Terrain.smoothRamp(xc - xk1, wk) + (t2 - t1)*Terrain.smoothRamp(xc - xk2, wk);
  end height;

end RigKinematics;
