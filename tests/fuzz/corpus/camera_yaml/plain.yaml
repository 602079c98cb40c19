width: 8
height: 6
fx: 6.5
fy: 6.5
cx: 3.5
cy: 2.5
depth_scale: 1000
