# The paper's simulation setup (Qi et al. 2016, section 5): 4 vehicles, 12 tasks,
# 200 m/s, 6 deg/s (r_min ~ 1.9 km), safety distance 3 km, convex and concave
# polygon no-fly zones in a ~120 km square. The paper does not print its
# coordinates; these are ours, chosen to exercise the same cases.
name: paper-4x12
origin: {lat: 45.75, lon: 126.63, alt: 150}
frame: local
safety_distance: 3000
mission:
  altitude: 1000
  max_deviation: 50
  acceptance_radius: 100
  end: rtl
  return_home: false
vehicles:
  - {id: 1, position: [4000, 8000], heading: 45, speed: 200, max_turn_rate: 6, cost_weight: 0.01, range: 600000}
  - {id: 2, position: [4000, 60000], heading: 90, speed: 200, max_turn_rate: 6, cost_weight: 0.01, range: 600000}
  - {id: 3, position: [4000, 112000], heading: 90, speed: 200, max_turn_rate: 6, cost_weight: 0.01, range: 600000}
  - {id: 4, position: [60000, 3000], heading: 0, speed: 200, max_turn_rate: 6, cost_weight: 0.01, range: 600000}
tasks:
  - {id: 1, position: [55000, 20000], score: 100, discount: 0.0005}
  - {id: 2, position: [30000, 60000], score: 120, discount: 0.0005}
  - {id: 3, position: [74000, 97000], score: 90, discount: 0.0005}
  - {id: 4, position: [100000, 60000], score: 110, discount: 0.0005}
  - {id: 5, position: [112000, 12000], score: 80, discount: 0.0005}
  - {id: 6, position: [45000, 115000], score: 100, discount: 0.0005}
  - {id: 7, position: [90000, 105000], score: 130, discount: 0.0005}
  - {id: 8, position: [58000, 45000], score: 100, discount: 0.0005}
  - {id: 9, position: [15000, 96000], score: 70, discount: 0.0005}
  - {id: 10, position: [110000, 95000], score: 150, discount: 0.0005}
  - {id: 11, position: [40000, 75000], score: 100, discount: 0.0005}
  - {id: 12, position: [75000, 35000], score: 90, discount: 0.0005}
no_fly_zones:
  - id: A   # convex pentagon
    polygon: [[25000, 30000], [40000, 25000], [48000, 38000], [38000, 50000], [24000, 45000]]
  - id: B   # concave U, open to the north
    polygon: [[62000, 62000], [86000, 62000], [86000, 90000], [78000, 90000], [78000, 70000], [70000, 70000], [70000, 90000], [62000, 90000]]
  - id: C   # convex triangle
    polygon: [[82000, 18000], [100000, 22000], [92000, 40000]]
  - id: D   # concave L
    polygon: [[25000, 85000], [50000, 85000], [50000, 93000], [33000, 93000], [33000, 108000], [25000, 108000]]
  - id: E   # convex quadrilateral touching C at a vertex
    polygon: [[100000, 22000], [114000, 30000], [108000, 44000], [96000, 38000]]
