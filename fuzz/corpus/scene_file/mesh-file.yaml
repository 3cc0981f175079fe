source: /tmp
objects:
  - {name: m, mesh: quad.gltf, position: [0, 0, 1]}
  - {name: p, mesh: missing.ply}
environment: {type: camera}
