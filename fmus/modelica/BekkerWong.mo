package BekkerWong
  "Semi-empirical rigid-wheel terramechanics of Bekker, Wong, Janosi and Hanamoto (dissertation Sec. 3.5.2, (3.32)-(3.40))"

  /* Stresses on the rim as functions of the rim angle zeta in [0, zeta_0]
     (zeta = 0 at the deepest point, the exit at zeta = 0, the entry at zeta_0):
       d(zeta)     = d_0 - r*(1 - cos(zeta))                                  (3.36)
       sigma(zeta) = (k_c/b + k_phi)*d(zeta)^n                                (3.32)
       j(zeta)     = r*((zeta_0 - zeta) - (1 - i)*(sin(zeta_0) - sin(zeta)))  (3.40)
       tau(zeta)   = (c + sigma*tan(phi))*(1 - exp(-j/k_j))                   (3.33), (3.34)
     and the patch integrals (3.35)
       F_z = r*b*int_0^zeta_0 (sigma*cos(zeta) + tau*sin(zeta)) dzeta
       F_x = r*b*int_0^zeta_0 (-sigma*sin(zeta) + tau*cos(zeta)) dzeta
     plus the moment of the shear stress about the axle, M = r^2*b*int tau dzeta
     (sigma acts radially and has no moment).

     Quadrature: the 16-point Gauss-Legendre rule on [0, zeta_0], written out
     (rumoca 0.9.13 compiles for loops in functions only with loop-independent
     bodies); nodes t_k and weights w_k are numpy.polynomial.legendre.leggauss(16),
     zeta_k = (zeta_0/2)*(1 + t_k). Against scipy.integrate.quad the rule is
     within 1e-5 relative for the dry-sand set of SingleWheelRig
     (tests/test_terramechanics.py checks 1e-3 through the FMU).

     Dynamic use (the printed model is a steady-state one): (3.40) splits into a
     rolling part r*((zeta_0 - zeta) - (sin(zeta_0) - sin(zeta))), which a rim
     turning without slip shears by, and the slip part i*r*(sin(zeta_0) - sin(zeta)).
     The rolling part is scaled by roll = tanh(omega*r/v_eps), the compaction term
     -sigma*sin(zeta) of F_x by travel = tanh(v/v_eps), so that a wheel at rest is
     pushed neither forward nor backward; driving forward faster than a few v_eps,
     both are 1 to round-off and the sums are (3.35) as printed. tau keeps the
     sign of j (a negative shear length shears backward). */

  function entryAngle
    "Entry angle zeta_0 = acos(1 - d_0/r) of the contact patch, from d(zeta_0) = 0 in (3.36); 0 without contact"
    input Real d_0(unit="m") "Maximum sinkage";
    input Real rad(unit="m") "Wheel radius";
    output Real zeta_0(unit="rad") "Entry angle";
  algorithm
    zeta_0 := acos(1 - min(max(d_0, 0), rad)/rad);
  end entryAngle;

  function normalStress
    "Bekker's pressure-sinkage relation sigma = (k_c/b + k_phi)*d^n (3.32) at the depth (3.36) of the rim point zeta"
    input Real zeta(unit="rad") "Angle on the rim, 0 at the deepest point";
    input Real d_0(unit="m") "Maximum sinkage";
    input Real rad(unit="m") "Wheel radius";
    input Real width(unit="m") "Wheel width b";
    input Real kc "Cohesive modulus k_c [N/m^(n+1)]";
    input Real kphi "Frictional modulus k_phi [N/m^(n+2)]";
    input Real n_exp(unit="1") "Sinkage exponent n";
    output Real sigma(unit="Pa") "Normal stress";
  protected
    Real depth(unit="m") "Depth d(zeta) of the rim point (3.36)";
  algorithm
    depth := max(d_0 - rad*(1 - cos(zeta)), 0); // (3.36)
    sigma := noEvent(if depth > 0 then (kc/width + kphi)*depth^n_exp else 0); // (3.32)
  end normalStress;

  function shearStress
    "Janosi-Hanamoto shear stress tau = (c + sigma*tan(phi))*(1 - exp(-|j|/k_j))*sign(j) (3.33), (3.34), j from (3.40) with the rolling factor"
    input Real zeta(unit="rad") "Angle on the rim";
    input Real zeta_0(unit="rad") "Entry angle";
    input Real sigma(unit="Pa") "Normal stress at zeta";
    input Real i_s(unit="1") "Slip (3.38)";
    input Real roll(unit="1") "Rolling factor of the shear length";
    input Real rad(unit="m") "Wheel radius";
    input Real cohesion(unit="Pa") "Cohesion";
    input Real phi_int(unit="rad") "Angle of internal friction";
    input Real kj(unit="m") "Shear deformation modulus";
    output Real tau(unit="Pa") "Shear stress, positive driving the wheel forward";
  protected
    Real shear_length(unit="m") "Shear length j(zeta) (3.40)";
  algorithm
    shear_length := roll*rad*((zeta_0 - zeta) - (sin(zeta_0) - sin(zeta))) + i_s*rad*(sin(zeta_0) - sin(zeta)); // (3.40)
    tau := (cohesion + sigma*tan(phi_int))*(1 - exp(-abs(shear_length)/kj)); // (3.33), (3.34)
    tau := noEvent(if shear_length < 0 then -tau else tau);
  end shearStress;

  function normalIntegrand
    "sigma*cos(zeta) + tau*sin(zeta), the normal-force integrand of (3.35)"
    input Real zeta(unit="rad") "Angle on the rim, 0 at the deepest point";
    input Real zeta_0(unit="rad") "Entry angle";
    input Real d_0(unit="m") "Maximum sinkage d_0 at zeta = 0 (3.36)";
    input Real i_s(unit="1") "Slip i (3.38), regularized, in [-1, 1]";
    input Real roll(unit="1") "Rolling factor in [-1, 1] of the shear length: 1 when the wheel turns forward (3.40)";
    input Real travel(unit="1") "Travel factor in [-1, 1] of the compaction term: 1 when the wheel moves forward";
    input Real rad(unit="m") "Wheel radius r";
    input Real width(unit="m") "Wheel width b";
    input Real kc "Cohesive modulus k_c (3.32) [N/m^(n+1)]";
    input Real kphi "Frictional modulus k_phi (3.32) [N/m^(n+2)]";
    input Real n_exp(unit="1") "Sinkage exponent n (3.32)";
    input Real cohesion(unit="Pa") "Cohesion (3.33)";
    input Real phi_int(unit="rad") "Angle of internal friction (3.33)";
    input Real kj(unit="m") "Shear deformation modulus k_j (3.34)";
    output Real value(unit="Pa") "Integrand";
  protected
    Real sigma(unit="Pa") "Normal stress";
  algorithm
    sigma := normalStress(zeta, d_0, rad, width, kc, kphi, n_exp);
    value := sigma*cos(zeta) + shearStress(zeta, zeta_0, sigma, i_s, roll, rad, cohesion, phi_int, kj)*sin(zeta);
  end normalIntegrand;

  function tangentialIntegrand
    "-travel*sigma*sin(zeta) + tau*cos(zeta), the drawbar-pull integrand of (3.35)"
    input Real zeta(unit="rad") "Angle on the rim, 0 at the deepest point";
    input Real zeta_0(unit="rad") "Entry angle";
    input Real d_0(unit="m") "Maximum sinkage d_0 at zeta = 0 (3.36)";
    input Real i_s(unit="1") "Slip i (3.38), regularized, in [-1, 1]";
    input Real roll(unit="1") "Rolling factor in [-1, 1] of the shear length: 1 when the wheel turns forward (3.40)";
    input Real travel(unit="1") "Travel factor in [-1, 1] of the compaction term: 1 when the wheel moves forward";
    input Real rad(unit="m") "Wheel radius r";
    input Real width(unit="m") "Wheel width b";
    input Real kc "Cohesive modulus k_c (3.32) [N/m^(n+1)]";
    input Real kphi "Frictional modulus k_phi (3.32) [N/m^(n+2)]";
    input Real n_exp(unit="1") "Sinkage exponent n (3.32)";
    input Real cohesion(unit="Pa") "Cohesion (3.33)";
    input Real phi_int(unit="rad") "Angle of internal friction (3.33)";
    input Real kj(unit="m") "Shear deformation modulus k_j (3.34)";
    output Real value(unit="Pa") "Integrand";
  protected
    Real sigma(unit="Pa") "Normal stress";
  algorithm
    sigma := normalStress(zeta, d_0, rad, width, kc, kphi, n_exp);
    value := -travel*sigma*sin(zeta) + shearStress(zeta, zeta_0, sigma, i_s, roll, rad, cohesion, phi_int, kj)*cos(zeta);
  end tangentialIntegrand;

  function shearIntegrand
    "tau(zeta), the integrand of the shear moment about the axle"
    input Real zeta(unit="rad") "Angle on the rim, 0 at the deepest point";
    input Real zeta_0(unit="rad") "Entry angle";
    input Real d_0(unit="m") "Maximum sinkage d_0 at zeta = 0 (3.36)";
    input Real i_s(unit="1") "Slip i (3.38), regularized, in [-1, 1]";
    input Real roll(unit="1") "Rolling factor in [-1, 1] of the shear length: 1 when the wheel turns forward (3.40)";
    input Real travel(unit="1") "Travel factor in [-1, 1] of the compaction term: 1 when the wheel moves forward";
    input Real rad(unit="m") "Wheel radius r";
    input Real width(unit="m") "Wheel width b";
    input Real kc "Cohesive modulus k_c (3.32) [N/m^(n+1)]";
    input Real kphi "Frictional modulus k_phi (3.32) [N/m^(n+2)]";
    input Real n_exp(unit="1") "Sinkage exponent n (3.32)";
    input Real cohesion(unit="Pa") "Cohesion (3.33)";
    input Real phi_int(unit="rad") "Angle of internal friction (3.33)";
    input Real kj(unit="m") "Shear deformation modulus k_j (3.34)";
    output Real value(unit="Pa") "Integrand";
  algorithm
    value := shearStress(zeta, zeta_0, normalStress(zeta, d_0, rad, width, kc, kphi, n_exp), i_s, roll, rad, cohesion, phi_int, kj);
  end shearIntegrand;

  function normalForce
    "Normal force F_z: first row of (3.35), 16-point Gauss-Legendre"
    input Real d_0(unit="m") "Maximum sinkage d_0 at zeta = 0 (3.36)";
    input Real i_s(unit="1") "Slip i (3.38), regularized, in [-1, 1]";
    input Real roll(unit="1") "Rolling factor in [-1, 1] of the shear length: 1 when the wheel turns forward (3.40)";
    input Real travel(unit="1") "Travel factor in [-1, 1] of the compaction term: 1 when the wheel moves forward";
    input Real rad(unit="m") "Wheel radius r";
    input Real width(unit="m") "Wheel width b";
    input Real kc "Cohesive modulus k_c (3.32) [N/m^(n+1)]";
    input Real kphi "Frictional modulus k_phi (3.32) [N/m^(n+2)]";
    input Real n_exp(unit="1") "Sinkage exponent n (3.32)";
    input Real cohesion(unit="Pa") "Cohesion (3.33)";
    input Real phi_int(unit="rad") "Angle of internal friction (3.33)";
    input Real kj(unit="m") "Shear deformation modulus k_j (3.34)";
    output Real value(unit="N") "Normal force F_z";
  protected
    Real zeta_0(unit="rad") "Entry angle, d(zeta_0) = 0 (3.36)";
    Real h(unit="rad") "Half the integration interval";
    Real acc(unit="Pa") "Weighted sum of the integrand over the 16 nodes";
  algorithm
    zeta_0 := entryAngle(d_0, rad);
    h := 0.5*zeta_0;
    acc := 0;
    acc := acc + 0.027152459411754176*normalIntegrand(h*(1 + (-0.9894009349916499)), zeta_0, d_0, i_s, roll, travel, rad, width, kc, kphi, n_exp, cohesion, phi_int, kj);
    acc := acc + 0.062253523938647456*normalIntegrand(h*(1 + (-0.9445750230732326)), zeta_0, d_0, i_s, roll, travel, rad, width, kc, kphi, n_exp, cohesion, phi_int, kj);
    acc := acc + 0.0951585116824926*normalIntegrand(h*(1 + (-0.8656312023878318)), zeta_0, d_0, i_s, roll, travel, rad, width, kc, kphi, n_exp, cohesion, phi_int, kj);
    acc := acc + 0.12462897125553407*normalIntegrand(h*(1 + (-0.755404408355003)), zeta_0, d_0, i_s, roll, travel, rad, width, kc, kphi, n_exp, cohesion, phi_int, kj);
    acc := acc + 0.1495959888165767*normalIntegrand(h*(1 + (-0.6178762444026438)), zeta_0, d_0, i_s, roll, travel, rad, width, kc, kphi, n_exp, cohesion, phi_int, kj);
    acc := acc + 0.16915651939500265*normalIntegrand(h*(1 + (-0.45801677765722737)), zeta_0, d_0, i_s, roll, travel, rad, width, kc, kphi, n_exp, cohesion, phi_int, kj);
    acc := acc + 0.18260341504492364*normalIntegrand(h*(1 + (-0.2816035507792589)), zeta_0, d_0, i_s, roll, travel, rad, width, kc, kphi, n_exp, cohesion, phi_int, kj);
    acc := acc + 0.18945061045506864*normalIntegrand(h*(1 + (-0.09501250983763744)), zeta_0, d_0, i_s, roll, travel, rad, width, kc, kphi, n_exp, cohesion, phi_int, kj);
    acc := acc + 0.18945061045506864*normalIntegrand(h*(1 + (0.09501250983763744)), zeta_0, d_0, i_s, roll, travel, rad, width, kc, kphi, n_exp, cohesion, phi_int, kj);
    acc := acc + 0.18260341504492364*normalIntegrand(h*(1 + (0.2816035507792589)), zeta_0, d_0, i_s, roll, travel, rad, width, kc, kphi, n_exp, cohesion, phi_int, kj);
    acc := acc + 0.16915651939500265*normalIntegrand(h*(1 + (0.45801677765722737)), zeta_0, d_0, i_s, roll, travel, rad, width, kc, kphi, n_exp, cohesion, phi_int, kj);
    acc := acc + 0.1495959888165767*normalIntegrand(h*(1 + (0.6178762444026438)), zeta_0, d_0, i_s, roll, travel, rad, width, kc, kphi, n_exp, cohesion, phi_int, kj);
    acc := acc + 0.12462897125553407*normalIntegrand(h*(1 + (0.755404408355003)), zeta_0, d_0, i_s, roll, travel, rad, width, kc, kphi, n_exp, cohesion, phi_int, kj);
    acc := acc + 0.0951585116824926*normalIntegrand(h*(1 + (0.8656312023878318)), zeta_0, d_0, i_s, roll, travel, rad, width, kc, kphi, n_exp, cohesion, phi_int, kj);
    acc := acc + 0.062253523938647456*normalIntegrand(h*(1 + (0.9445750230732326)), zeta_0, d_0, i_s, roll, travel, rad, width, kc, kphi, n_exp, cohesion, phi_int, kj);
    acc := acc + 0.027152459411754176*normalIntegrand(h*(1 + (0.9894009349916499)), zeta_0, d_0, i_s, roll, travel, rad, width, kc, kphi, n_exp, cohesion, phi_int, kj);
    value := noEvent(if d_0 > 0 then rad*width*h*acc else 0); // (3.35)
  end normalForce;

  function drawbarPull
    "Drawbar pull F_x: second row of (3.35), 16-point Gauss-Legendre"
    input Real d_0(unit="m") "Maximum sinkage d_0 at zeta = 0 (3.36)";
    input Real i_s(unit="1") "Slip i (3.38), regularized, in [-1, 1]";
    input Real roll(unit="1") "Rolling factor in [-1, 1] of the shear length: 1 when the wheel turns forward (3.40)";
    input Real travel(unit="1") "Travel factor in [-1, 1] of the compaction term: 1 when the wheel moves forward";
    input Real rad(unit="m") "Wheel radius r";
    input Real width(unit="m") "Wheel width b";
    input Real kc "Cohesive modulus k_c (3.32) [N/m^(n+1)]";
    input Real kphi "Frictional modulus k_phi (3.32) [N/m^(n+2)]";
    input Real n_exp(unit="1") "Sinkage exponent n (3.32)";
    input Real cohesion(unit="Pa") "Cohesion (3.33)";
    input Real phi_int(unit="rad") "Angle of internal friction (3.33)";
    input Real kj(unit="m") "Shear deformation modulus k_j (3.34)";
    output Real value(unit="N") "Drawbar pull F_x";
  protected
    Real zeta_0(unit="rad") "Entry angle, d(zeta_0) = 0 (3.36)";
    Real h(unit="rad") "Half the integration interval";
    Real acc(unit="Pa") "Weighted sum of the integrand over the 16 nodes";
  algorithm
    zeta_0 := entryAngle(d_0, rad);
    h := 0.5*zeta_0;
    acc := 0;
    acc := acc + 0.027152459411754176*tangentialIntegrand(h*(1 + (-0.9894009349916499)), zeta_0, d_0, i_s, roll, travel, rad, width, kc, kphi, n_exp, cohesion, phi_int, kj);
    acc := acc + 0.062253523938647456*tangentialIntegrand(h*(1 + (-0.9445750230732326)), zeta_0, d_0, i_s, roll, travel, rad, width, kc, kphi, n_exp, cohesion, phi_int, kj);
    acc := acc + 0.0951585116824926*tangentialIntegrand(h*(1 + (-0.8656312023878318)), zeta_0, d_0, i_s, roll, travel, rad, width, kc, kphi, n_exp, cohesion, phi_int, kj);
    acc := acc + 0.12462897125553407*tangentialIntegrand(h*(1 + (-0.755404408355003)), zeta_0, d_0, i_s, roll, travel, rad, width, kc, kphi, n_exp, cohesion, phi_int, kj);
    acc := acc + 0.1495959888165767*tangentialIntegrand(h*(1 + (-0.6178762444026438)), zeta_0, d_0, i_s, roll, travel, rad, width, kc, kphi, n_exp, cohesion, phi_int, kj);
    acc := acc + 0.16915651939500265*tangentialIntegrand(h*(1 + (-0.45801677765722737)), zeta_0, d_0, i_s, roll, travel, rad, width, kc, kphi, n_exp, cohesion, phi_int, kj);
    acc := acc + 0.18260341504492364*tangentialIntegrand(h*(1 + (-0.2816035507792589)), zeta_0, d_0, i_s, roll, travel, rad, width, kc, kphi, n_exp, cohesion, phi_int, kj);
    acc := acc + 0.18945061045506864*tangentialIntegrand(h*(1 + (-0.09501250983763744)), zeta_0, d_0, i_s, roll, travel, rad, width, kc, kphi, n_exp, cohesion, phi_int, kj);
    acc := acc + 0.18945061045506864*tangentialIntegrand(h*(1 + (0.09501250983763744)), zeta_0, d_0, i_s, roll, travel, rad, width, kc, kphi, n_exp, cohesion, phi_int, kj);
    acc := acc + 0.18260341504492364*tangentialIntegrand(h*(1 + (0.2816035507792589)), zeta_0, d_0, i_s, roll, travel, rad, width, kc, kphi, n_exp, cohesion, phi_int, kj);
    acc := acc + 0.16915651939500265*tangentialIntegrand(h*(1 + (0.45801677765722737)), zeta_0, d_0, i_s, roll, travel, rad, width, kc, kphi, n_exp, cohesion, phi_int, kj);
    acc := acc + 0.1495959888165767*tangentialIntegrand(h*(1 + (0.6178762444026438)), zeta_0, d_0, i_s, roll, travel, rad, width, kc, kphi, n_exp, cohesion, phi_int, kj);
    acc := acc + 0.12462897125553407*tangentialIntegrand(h*(1 + (0.755404408355003)), zeta_0, d_0, i_s, roll, travel, rad, width, kc, kphi, n_exp, cohesion, phi_int, kj);
    acc := acc + 0.0951585116824926*tangentialIntegrand(h*(1 + (0.8656312023878318)), zeta_0, d_0, i_s, roll, travel, rad, width, kc, kphi, n_exp, cohesion, phi_int, kj);
    acc := acc + 0.062253523938647456*tangentialIntegrand(h*(1 + (0.9445750230732326)), zeta_0, d_0, i_s, roll, travel, rad, width, kc, kphi, n_exp, cohesion, phi_int, kj);
    acc := acc + 0.027152459411754176*tangentialIntegrand(h*(1 + (0.9894009349916499)), zeta_0, d_0, i_s, roll, travel, rad, width, kc, kphi, n_exp, cohesion, phi_int, kj);
    value := noEvent(if d_0 > 0 then rad*width*h*acc else 0); // (3.35)
  end drawbarPull;

  function shearMoment
    "Shear moment about the axle: r^2*b*int tau dzeta, 16-point Gauss-Legendre"
    input Real d_0(unit="m") "Maximum sinkage d_0 at zeta = 0 (3.36)";
    input Real i_s(unit="1") "Slip i (3.38), regularized, in [-1, 1]";
    input Real roll(unit="1") "Rolling factor in [-1, 1] of the shear length: 1 when the wheel turns forward (3.40)";
    input Real travel(unit="1") "Travel factor in [-1, 1] of the compaction term: 1 when the wheel moves forward";
    input Real rad(unit="m") "Wheel radius r";
    input Real width(unit="m") "Wheel width b";
    input Real kc "Cohesive modulus k_c (3.32) [N/m^(n+1)]";
    input Real kphi "Frictional modulus k_phi (3.32) [N/m^(n+2)]";
    input Real n_exp(unit="1") "Sinkage exponent n (3.32)";
    input Real cohesion(unit="Pa") "Cohesion (3.33)";
    input Real phi_int(unit="rad") "Angle of internal friction (3.33)";
    input Real kj(unit="m") "Shear deformation modulus k_j (3.34)";
    output Real value(unit="N.m") "Shear moment about the axle";
  protected
    Real zeta_0(unit="rad") "Entry angle, d(zeta_0) = 0 (3.36)";
    Real h(unit="rad") "Half the integration interval";
    Real acc(unit="Pa") "Weighted sum of the integrand over the 16 nodes";
  algorithm
    zeta_0 := entryAngle(d_0, rad);
    h := 0.5*zeta_0;
    acc := 0;
    acc := acc + 0.027152459411754176*shearIntegrand(h*(1 + (-0.9894009349916499)), zeta_0, d_0, i_s, roll, travel, rad, width, kc, kphi, n_exp, cohesion, phi_int, kj);
    acc := acc + 0.062253523938647456*shearIntegrand(h*(1 + (-0.9445750230732326)), zeta_0, d_0, i_s, roll, travel, rad, width, kc, kphi, n_exp, cohesion, phi_int, kj);
    acc := acc + 0.0951585116824926*shearIntegrand(h*(1 + (-0.8656312023878318)), zeta_0, d_0, i_s, roll, travel, rad, width, kc, kphi, n_exp, cohesion, phi_int, kj);
    acc := acc + 0.12462897125553407*shearIntegrand(h*(1 + (-0.755404408355003)), zeta_0, d_0, i_s, roll, travel, rad, width, kc, kphi, n_exp, cohesion, phi_int, kj);
    acc := acc + 0.1495959888165767*shearIntegrand(h*(1 + (-0.6178762444026438)), zeta_0, d_0, i_s, roll, travel, rad, width, kc, kphi, n_exp, cohesion, phi_int, kj);
    acc := acc + 0.16915651939500265*shearIntegrand(h*(1 + (-0.45801677765722737)), zeta_0, d_0, i_s, roll, travel, rad, width, kc, kphi, n_exp, cohesion, phi_int, kj);
    acc := acc + 0.18260341504492364*shearIntegrand(h*(1 + (-0.2816035507792589)), zeta_0, d_0, i_s, roll, travel, rad, width, kc, kphi, n_exp, cohesion, phi_int, kj);
    acc := acc + 0.18945061045506864*shearIntegrand(h*(1 + (-0.09501250983763744)), zeta_0, d_0, i_s, roll, travel, rad, width, kc, kphi, n_exp, cohesion, phi_int, kj);
    acc := acc + 0.18945061045506864*shearIntegrand(h*(1 + (0.09501250983763744)), zeta_0, d_0, i_s, roll, travel, rad, width, kc, kphi, n_exp, cohesion, phi_int, kj);
    acc := acc + 0.18260341504492364*shearIntegrand(h*(1 + (0.2816035507792589)), zeta_0, d_0, i_s, roll, travel, rad, width, kc, kphi, n_exp, cohesion, phi_int, kj);
    acc := acc + 0.16915651939500265*shearIntegrand(h*(1 + (0.45801677765722737)), zeta_0, d_0, i_s, roll, travel, rad, width, kc, kphi, n_exp, cohesion, phi_int, kj);
    acc := acc + 0.1495959888165767*shearIntegrand(h*(1 + (0.6178762444026438)), zeta_0, d_0, i_s, roll, travel, rad, width, kc, kphi, n_exp, cohesion, phi_int, kj);
    acc := acc + 0.12462897125553407*shearIntegrand(h*(1 + (0.755404408355003)), zeta_0, d_0, i_s, roll, travel, rad, width, kc, kphi, n_exp, cohesion, phi_int, kj);
    acc := acc + 0.0951585116824926*shearIntegrand(h*(1 + (0.8656312023878318)), zeta_0, d_0, i_s, roll, travel, rad, width, kc, kphi, n_exp, cohesion, phi_int, kj);
    acc := acc + 0.062253523938647456*shearIntegrand(h*(1 + (0.9445750230732326)), zeta_0, d_0, i_s, roll, travel, rad, width, kc, kphi, n_exp, cohesion, phi_int, kj);
    acc := acc + 0.027152459411754176*shearIntegrand(h*(1 + (0.9894009349916499)), zeta_0, d_0, i_s, roll, travel, rad, width, kc, kphi, n_exp, cohesion, phi_int, kj);
    value := noEvent(if d_0 > 0 then rad*rad*width*h*acc else 0); // r^2*b*int tau
  end shearMoment;

  function slipRatio
    "Slip i = v_sl/max(|omega*r|, |v|, v_eps), limited to [-1, 1]: (3.38) i = 1 - v/(omega*r) when driving (omega*r > v > 0), the skid (omega*r - v)/|v| when braking"
    input Real slip_speed(unit="m/s") "Slip velocity omega*r - v (3.39 at zeta = 0)";
    input Real v_rim(unit="m/s") "Rim speed omega*r";
    input Real v_travel(unit="m/s") "Travel speed v along the ground";
    input Real v_eps(unit="m/s") "Regularization speed (slip at rest is 0)";
    output Real i_s(unit="1") "Slip";
  algorithm
    i_s := min(max(slip_speed/max(max(abs(v_rim), abs(v_travel)), v_eps), -1), 1);
  end slipRatio;

end BekkerWong;
