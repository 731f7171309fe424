"""Servo hardware along the data path: dxl/ (the wire), drive/ (what a cycle does), host/
(the arm host process), sim/ (simulated servos), arm configs, the ECS adapter and the
ArmHandle every holder of an arm uses."""
