model WheelContact
  "Wheel-ground contact of one wheel, three laws chosen by contact_model: 0 synthesis model (3.67)-(3.69), (3.84)-(3.86); 1 TerRA (3.41)-(3.66); 2 Bekker-Wong (3.32)-(3.40); for 3 (SCM, outside this component) its forces are 0. Used by SingleWheelRig (one) and RoverPlant (one per wheel)"

  /* The model that uses it defines the contact kinematics (d, d_dot, v_cx,
     v_slip, omega, tan_incline) and the five TerRA states (d_nEff, d_peak, j_m,
     x_m, s_res: they keep their names in that model, whose FMU exposes them),
     and integrates the gated rates d_nEff_rate .. s_res_rate. Each connecting
     equation is a copy "a = 1.0*b": rumoca 0.9.13 orders a plain alias
     "a = b" before the equations that define b (README, "Modelling rules").
     The terms of a law are evaluated only when it is selected (noEvent-guarded
     if-expressions); the TerRA rates are 0 for the other laws.

     TerRA as implemented, its parameter set and the reasons for each
     regularization: the header of SingleWheelRig.mo. Bekker-Wong: package
     BekkerWong; the normal force carries a damper bw_d_damp*d_dot that sets in
     over bw_F_ramp, and the drive axis feels the shear moment (sigma is
     radial) instead of r_wheel*F_x. */

  extends SoilParameters;
  parameter Integer contact_model(min = 0, max = 3) = 0 "Contact law: 0 = synthesis model (3.69), (3.85); 1 = TerRA (3.41)-(3.66); 2 = Bekker-Wong (3.32)-(3.40); 3 = SCM, computed by the FMU runtime's soil grid (this component's forces are then 0)";
  parameter Units.Length r_wheel = 0.125 "Wheel radius";
  parameter Units.Mass m_wheel = 16.67 "Mass the wheel carries (a sixth of the rover): TerRA's d* (3.52) and damping (3.48)";
  parameter Units.Length b_wheel = 0.12 "Wheel width, for the soil models";
  parameter Units.Acceleration g = 9.81 "Gravitational acceleration (3.64)";

  // Synthesis model (3.69), (3.85)
  parameter Units.TranslationalSpringConstant k_s = 1e5 "Normal contact stiffness (3.69)";
  parameter Units.TranslationalDampingConstant k_d = 6324.56 "Normal contact damping (3.69)";
  parameter Units.Ratio mu_x = 0.531709431661479 "Longitudinal friction coefficient tan(phi_SS) (3.78), (3.85): tan(28 deg)";
  parameter Units.InverseVelocity k_vx = 10 "Slip-velocity scaling of the longitudinal tanh (3.85)";

  // TerRA (3.41)-(3.66): the soil parameters terra_*, bw_* of SoilParameters, and these derived ones
  parameter Units.Length terra_d_star = (m_wheel*g/terra_k_s)^(1/terra_k_exp) "Minimum sinkage d* (3.52) under m_wheel, derived";
  parameter Units.Ratio terra_tan_phi = tan(terra_phi) "tan(phi), derived";
  parameter Units.Ratio terra_K_pass = tan(0.785398163397448 + 0.5*terra_phi) "tan(pi/4 + phi/2) of (3.64), derived";
  parameter Units.TranslationalDampingConstant terra_c_damp = terra_k_d*2*sqrt(terra_k_s*m_wheel) "Damping coefficient k_d*2*sqrt(k_s*m) of (3.48) with m = m_wheel, derived";

  // Kinematics and TerRA states, defined by the model that uses the contact
  Units.Length d "Sinkage along the ground normal (3.67)";
  Units.Velocity d_dot "Sinkage rate (3.68)";
  Units.Velocity v_cx "Contact point velocity along the ground tangent in the driving direction (3.83)";
  Units.Velocity v_slip "Slip velocity omega*r - v_cx (3.84), (3.50)";
  Units.AngularVelocity omega "Wheel rate about the drive axis";
  Units.Ratio tan_incline "tan(alpha) of the ground inclination in the driving direction (3.54)";
  Units.Length d_nEff "TerRA non-effective sinkage d_nEff (3.58) (state of the user)";
  Units.Length d_peak "TerRA peak sinkage d_peak (3.43), (3.59) (state of the user)";
  Units.Length j_m "TerRA shear length j_m (3.61) (state of the user)";
  Units.Length x_m "TerRA shear point x_m (3.62) (state of the user)";
  Units.Energy s_res "TerRA integrator of the resistance PI law (3.65) (state of the user)";

  // Results for the model that uses the contact
  Units.Force normal_force "Normal force of the selected law (3.69), (3.49), (3.35), >= 0";
  Units.Force force_x "Longitudinal force on the wheel along the ground tangent (3.85), (3.66), (3.35)";
  Units.Torque contact_torque "Torque of the contact forces about the drive axis, against the drive (3.27)";
  Units.Length effective_sinkage "Effective sinkage d_eff (3.41): TerRA's d - d_nEff, else d";
  Units.Length slip_sinkage "Non-effective sinkage d_nEff (3.41): TerRA only, else 0";
  Units.Velocity d_nEff_rate "der(d_nEff) (3.58), 0 unless TerRA";
  Units.Velocity d_peak_rate "der(d_peak) (3.59), 0 unless TerRA";
  Units.Velocity j_m_rate "der(j_m) (3.61), 0 unless TerRA";
  Units.Velocity x_m_rate "der(x_m) (3.62), 0 unless TerRA";
  Units.Force s_res_rate "der(s_res) (3.65), 0 unless TerRA";

  // TerRA (contact_model = 1; the expensive terms are 0 otherwise)
  Units.Ratio terra_on "1 when contact_model = 1, else 0";
  Units.Length terra_d_eff "Effective sinkage d - d_nEff (3.41)";
  Units.Length terra_top "Peak sinkage in effect max(d_peak, d_eff): beyond the peak the virgin curve holds";
  Units.Force terra_F_peak "Peak force (3.44)";
  Units.Length terra_layer "Elastic layer Delta_el (3.47)";
  Units.Force terra_F_spring "Spring force (3.45) with d_pl = d_peak - Delta_el (3.46)";
  Units.Ratio terra_contact "1 while the spring force is positive, else 0";
  Units.Length terra_length "Contact length l (3.55)";
  Units.Velocity terra_d_sls "Slip-sinkage rate (3.51)";
  Units.Velocity terra_d_out "Outward sinkage rate (3.53)";
  Units.Velocity terra_d_out_peak "Peak share of the outward rate (3.57)";
  Units.Velocity terra_d_nEff_rate "Rate of the non-effective sinkage (3.56), (3.58)";
  Units.Velocity terra_d_eff_rate "Effective sinkage rate (3.42)";
  Units.Velocity terra_d_peak_rate "Peak sinkage rate (3.43), (3.59)";
  Units.Force terra_F_damp "Damping force (3.48)";
  Units.Force terra_F_N "Normal force (3.49)";
  Units.Force terra_F_tr "Traction force magnitude (3.63)";
  Units.Force terra_F_res_max "Maximum resistance force (3.64)";
  Units.Force terra_F_res_pi "Resistance PI law (3.65)";
  Units.Force terra_F_res "Limited resistance force (3.66)";
  Units.Force terra_F_x "Longitudinal force on the wheel (3.66), positive forward";
  Units.Length terra_x_m_target "Target of the shear-point filter (3.62)";

  // Bekker-Wong (contact_model = 2; 0 otherwise)
  Units.Ratio bw_i_slip "Slip (3.38), regularized";
  Units.Ratio bw_roll "Rolling factor tanh(omega*r/v_eps)";
  Units.Ratio bw_travel "Travel factor tanh(v_cx/v_eps)";
  Units.Force bw_F_z "Normal force of (3.35)";
  Units.Force bw_F_N "Normal force with the damper";
  Units.Force bw_F_x "Drawbar pull of (3.35)";
  Units.Torque bw_M "Shear moment about the axle";

equation
  // TerRA (3.41)-(3.66)
  terra_on = noEvent(if contact_model == 1 then 1 else 0);
  terra_d_eff = d - d_nEff; // (3.41)
  terra_top = max(d_peak, terra_d_eff);
  terra_F_peak = noEvent(if contact_model == 1 then TerRA.peakForce(terra_top, terra_k_s, terra_k_exp) else 0); // (3.44)
  terra_layer = terra_F_peak/terra_k_el; // (3.47)
  terra_F_spring = max(terra_k_el*(terra_d_eff - (terra_top - terra_layer)), 0); // (3.45), (3.46)
  terra_contact = noEvent(if terra_F_spring > 0 then 1 else 0);
  terra_length = noEvent(if contact_model == 1 then TerRA.contactLength(d, r_wheel) else 0); // (3.55)
  terra_d_sls = noEvent(if contact_model == 1 and terra_F_spring > 0 then TerRA.slipSinkageRate(d, v_slip, terra_k_sls_max, terra_k_sls_0, terra_k_sls_exp) else 0); // (3.51)
  terra_d_out = noEvent(if contact_model == 1 then TerRA.outwardRate(d, terra_d_star, terra_length, v_cx, tan_incline, terra_tan_phi, terra_l_min) else 0); // (3.52)-(3.54)
  terra_d_out_peak = noEvent(if contact_model == 1 then TerRA.peakShare(d_peak, terra_d_eff, terra_layer)*terra_d_out else 0); // (3.57)
  terra_d_nEff_rate = terra_d_sls - (terra_d_out - terra_d_out_peak)*min(max(d_nEff, 0)/terra_d_guard, 1); // (3.56), (3.58)
  terra_d_eff_rate = d_dot - terra_d_nEff_rate; // (3.42)
  terra_d_peak_rate = noEvent(if terra_d_eff >= d_peak then max(terra_d_eff_rate, 0) + (terra_d_eff - d_peak)/terra_T_peak else -terra_d_out_peak); // (3.43), (3.59)
  terra_F_damp = min(terra_F_spring/terra_F_ramp, 1)*terra_c_damp*max(terra_d_eff_rate, 0); // (3.48), set in over terra_F_ramp
  terra_F_N = max(terra_F_spring + terra_F_damp, 0); // (3.49)
  terra_F_tr = noEvent(if contact_model == 1 then (terra_F_N*terra_tan_phi + terra_coh*b_wheel*terra_length)*TerRA.tractionShare(j_m, x_m, max(terra_length, terra_l_min), terra_k_j) else 0); // (3.33), (3.63)
  terra_F_res_max = noEvent(if contact_model == 1 then TerRA.passiveResistance(d, terra_rho, g, terra_K_pass, terra_coh, terra_b_res) else 0); // (3.64)
  terra_F_res_pi = terra_k_P*(v_cx*terra_F_res_max + terra_k_I*s_res); // (3.65)
  terra_F_res = min(max(terra_F_res_pi, -terra_F_res_max), terra_F_res_max); // (3.66)
  terra_F_x = noEvent(if contact_model == 1 then terra_F_tr*tanh(v_slip/terra_k_v) - terra_F_res else 0); // (3.66), on the wheel, positive forward
  terra_x_m_target = noEvent(if contact_model == 1 then TerRA.shearPointTarget(v_cx, v_slip, j_m, terra_v_min) else 0); // (3.62)
  d_nEff_rate = terra_on*terra_d_nEff_rate; // (3.58)
  d_peak_rate = terra_on*terra_d_peak_rate; // (3.59)
  j_m_rate = terra_on*terra_contact*v_slip; // (3.61)
  x_m_rate = terra_on*(terra_x_m_target - x_m)/terra_T_xm; // (3.62)
  s_res_rate = terra_on*(v_cx*terra_F_res_max - (terra_F_res_pi - terra_F_res)/(terra_k_P*terra_k_aw)); // (3.65)

  // Bekker-Wong (3.32)-(3.40)
  bw_i_slip = noEvent(if contact_model == 2 then BekkerWong.slipRatio(v_slip, omega*r_wheel, v_cx, bw_v_eps) else 0); // (3.38)
  bw_roll = noEvent(if contact_model == 2 then tanh(omega*r_wheel/bw_v_eps) else 0);
  bw_travel = noEvent(if contact_model == 2 then tanh(v_cx/bw_v_eps) else 0);
  bw_F_z = noEvent(if contact_model == 2 then BekkerWong.normalForce(d, bw_i_slip, bw_roll, bw_travel, r_wheel, b_wheel, bw_k_c, bw_k_phi, bw_n, bw_coh, bw_phi, bw_k_j) else 0); // (3.35)
  bw_F_x = noEvent(if contact_model == 2 then BekkerWong.drawbarPull(d, bw_i_slip, bw_roll, bw_travel, r_wheel, b_wheel, bw_k_c, bw_k_phi, bw_n, bw_coh, bw_phi, bw_k_j) else 0); // (3.35)
  bw_M = noEvent(if contact_model == 2 then BekkerWong.shearMoment(d, bw_i_slip, bw_roll, bw_travel, r_wheel, b_wheel, bw_k_c, bw_k_phi, bw_n, bw_coh, bw_phi, bw_k_j) else 0);
  bw_F_N = noEvent(if contact_model == 2 and d > 0 then max(bw_F_z + min(bw_F_z/bw_F_ramp, 1)*bw_d_damp*d_dot, 0) else 0);

  // The selected law
  normal_force = noEvent(if contact_model == 1 then terra_F_N
    else if contact_model == 2 then bw_F_N
    else if contact_model == 0 and d > 0 and k_s*d + k_d*d_dot > 0 then k_s*d + k_d*d_dot else 0); // (3.69), no adhesion; (3.49), (3.35)
  force_x = noEvent(if contact_model == 1 then terra_F_x
    else if contact_model == 2 then bw_F_x
    else normal_force*mu_x*tanh(k_vx*v_slip)); // (3.85); (3.66), (3.35)
  contact_torque = noEvent(if contact_model == 2 then bw_M else r_wheel*force_x); // (3.27): Bekker-Wong's shear moment, else r*F_x
  effective_sinkage = noEvent(if contact_model == 1 then terra_d_eff else d); // (3.41)
  slip_sinkage = noEvent(if contact_model == 1 then d_nEff else 0); // (3.41)
end WheelContact;
