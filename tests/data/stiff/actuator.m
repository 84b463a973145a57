function [A,B,C,D] = actuator
% TVC Actuator
% Engine Nozzle Hydraulic Actuator Model
% Source: Space_Plane_T82_stiff.Inp: actuator 'TVC Actuator'
% Converted by flixpy
% Inputs  (2):
%   1  Nozzle deflection command (rad)
%   2  Load torque (ft-lb)
% States  (4):
%   1  Piston displacement x_p (ft)
%   2  Nozzle deflection (rad)
%   3  Nozzle deflection rate (rad/sec)
%   4  DPF low-passed ram force (lb)
% Outputs (3):
%   1  Nozzle deflection (rad)
%   2  Nozzle deflection rate (rad/sec)
%   3  Nozzle deflection acceleration (rad/sec^2)
A = [
   -85.905000000000001  78.120000000000005  0  1.8e-05
   0  0  1  0
   6289.855072463768  -15638.202898550724  -23.913043478260871  0
   13823064.770932071  -34281200.631911539  0  -7.8988941548183265
];
B = [
   135  0
   0  0
   0  0.0014492753623188406
   0  0
];
C = [
   0  1  0  0
   0  0  1  0
   6289.855072463768  -15638.202898550724  -23.913043478260871  0
];
D = [
   0  0
   0  0
   0  0.0014492753623188406
];
end
