map_to_color: true
undistort: true
crop:   {enabled: true, coverage: 0.98, rect: [0, 0, 320, 240]}
holes:  {enabled: true, max_area: 600, radius: 3, color_sigma: 12}
filter: {enabled: true, radius: 8, eps: 1e-4, subsample: 1, guide: depth}
