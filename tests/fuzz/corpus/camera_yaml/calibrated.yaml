%YAML:1.0
---
width: 8
height: 6
fx: 5.3539999999999998e+02
fy: 5.3920000000000005e+02
cx: 3.2010000000000002e+02
cy: 2.4759999999999999e+02
depth_scale: 5000.
crf: "response.txt"
vignetting: "vignetting.exr"
