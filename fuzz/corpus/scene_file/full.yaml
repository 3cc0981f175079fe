source: seq
frames: [0, 5]
objects:
  - name: ball
    mesh: sphere
    radius: 0.15
    position: [0.1, 0.0, 1.2]
    rotation: [0, 0, 0]
    scale: 1.0
    casts_shadows: true
    material: {base_color: [0.95, 0.95, 0.95], roughness: 0.1, metalness: 1.0, reflectance: 0.5,
               tiling: [1, 1], offset: [0, 0]}
  - {name: crate, mesh: box, size: [0.2, 0.1, 0.3], position: [0, 0, 1], scale: [1, 2, 1]}
  - {name: floor, mesh: plane, size: [1, 1], position: [0, 0.5, 1]}
  - {name: ring, mesh: torus, major_radius: 0.2, minor_radius: 0.05, position: [0, 0, 1.5]}
real_surfaces:
  default: {roughness: 0.8, reflectance: 0.5, metalness: 0.0, base_color: [1, 1, 1],
            mode: shadow_only}
  regions:
    - {rect: [10, 20, 100, 50], roughness: 0.2, metalness: 1.0, mode: relight}
lights:
  - {type: directional, direction: [0.3, 1.0, 0.2], intensity: 3.0, color: [1, 1, 1], shadows: true}
  - {type: point, position: [0, -1, 1], intensity: 1.0, range: 5}
  - {type: spot, position: [0, -1, 1], direction: [0, 1, 0], inner_angle: 20, outer_angle: 30}
  - {type: area, position: [0, -1, 1], direction: [0, 1, 0], size: [0.6, 0.4], intensity: 2.0}
  - {type: estimated, intensity: 1.0, shadows: true}
environment: {type: estimated, method: stitch+lut, size: 64, every: 4, backend: cpu}
manipulations:
  - {shape: bump, position: [0, 0, 1], normal: [0, -1, 0], radius: 0.1, height: 0.05}
render: {exposure: 1.0, fxaa: true, shadow_map_size: 2048, pcf_radius: 1, soft_edge: 0.01,
         diffuse: burley}
conditioning:
  map_to_color: true
  undistort: true
  crop:   {enabled: true, coverage: 0.98, rect: [0, 0, 320, 240]}
  holes:  {enabled: true, max_area: 600, radius: 3, color_sigma: 12}
  filter: {enabled: true, radius: 8, eps: 1e-4, subsample: 1, guide: depth}
normals:
  method: central_difference
  radius: 3
  smoothing: 3
  jump_base: 0.02
  jump_per_metre: 0.04
  planes:   {detect_every: 10, min_inliers: 3000, max_planes: 16}
  blending: {mode: angle_weighted, exponent: 12, rnm_radius: 7, snap_near_edges: -1}
