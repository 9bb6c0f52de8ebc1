# Smallest useful scenario: 2 vehicles, 4 tasks, one zone. Fast to plan; used in tests.
name: tiny-2x4
origin: {lat: 47.397742, lon: 8.545594, alt: 488}
frame: local
safety_distance: 300
mission:
  altitude: 120
  max_deviation: 10
  acceptance_radius: 20
  end: rtl
  return_home: true
vehicles:
  - {id: 1, position: [0, 0], heading: 0, speed: 25, max_turn_rate: 15, cost_weight: 0.01, range: 40000}
  - {id: 2, position: [3000, 0], heading: 0, speed: 25, max_turn_rate: 15, cost_weight: 0.01, range: 40000}
tasks:
  - {id: a, position: [-500, 3000], score: 50, discount: 0.001}
  - {id: b, position: [1500, 4200], score: 60, discount: 0.001}
  - {id: c, position: [3500, 3200], score: 40, discount: 0.001}
  - {id: d, position: [1500, -1500], score: 30, discount: 0.001}
no_fly_zones:
  - id: lake
    polygon: [[800, 1200], [2200, 1200], [2400, 2600], [600, 2600]]
