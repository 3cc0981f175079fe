source: synth://table?frames=4
frames: [0, 5]                # half-open
objects:
  - name: ball
    mesh: sphere              # primitive, or a file path
    radius: 0.15
    position: [0.1, 0.0, 1.2] # metres, world frame
    material: {base_color: [0.95, 0.95, 0.95], roughness: 0.1, metalness: 1.0}
real_surfaces:
  default: {roughness: 0.8, reflectance: 0.5, metalness: 0.0}
lights:
  - {type: directional, direction: [0.3, 1.0, 0.2], intensity: 3.0, shadows: true}
environment: {type: constant, radiance: [0.2, 0.2, 0.25], intensity: 1.0}
render: {exposure: auto}
