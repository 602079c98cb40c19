%YAML:1.0
---
name: seed
ambient: [ 0., 0., 0. ]
path:
   look_at: [ 0., 0., 0. ]
   start: [ 0., -2., 0. ]
   up: [ 0., 0., 1. ]
   radius_m: 5.0000000000000000e-01
shapes:
   -
      name: tetra
      kind: mesh
      position: [ 0., 0., 0. ]
      rotation_deg: [ 0., 0., 0. ]
      mesh: "mesh.ply"
      mesh_scale: 5.0000000000000000e-01
      material:
         albedo: [ 5.0000000000000000e-01, 5.0000000000000000e-01,
             5.0000000000000000e-01 ]
         emission: [ 0., 0., 0. ]
         texture:
            kind: checker
            scale_m: 5.0000000000000003e-02
            contrast: 5.0000000000000000e-01
            seed: 1
   -
      name: ball
      kind: sphere
      position: [ 1., 0., 0. ]
      rotation_deg: [ 10., 1.9999999999999996e+01,
          2.9999999999999996e+01 ]
      radius: 5.0000000000000000e-01
      material:
         albedo: [ 5.0000000000000000e-01, 5.0000000000000000e-01,
             5.0000000000000000e-01 ]
         emission: [ 0., 0., 0. ]
         texture:
            kind: none
            scale_m: 5.0000000000000003e-02
            contrast: 5.0000000000000000e-01
            seed: 1
   -
      name: floor
      kind: plane
      position: [ 0., 0., 0. ]
      rotation_deg: [ 0., 0., 0. ]
      size: [ 4., 4. ]
      material:
         albedo: [ 5.0000000000000000e-01, 5.0000000000000000e-01,
             5.0000000000000000e-01 ]
         emission: [ 0., 0., 0. ]
         texture:
            kind: none
            scale_m: 5.0000000000000003e-02
            contrast: 5.0000000000000000e-01
            seed: 1
point_lights:
   -
      position: [ 0., 0., 2. ]
      intensity: [ 1., 1., 1. ]
area_lights:
   -
      name: window
      position: [ 0., 2., 1. ]
      rotation_deg: [ 8.9999999999999986e+01, 0., 0. ]
      size: [ 1., 1. ]
      radiance: [ 1., 1., 1. ]
      samples: 4
      visible: 1
