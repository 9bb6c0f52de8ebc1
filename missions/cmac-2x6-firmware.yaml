# A scenario the SITL firmware's airframes can fly (ArduPlane's plane model and PX4's SIH
# airplane, which tops out near 14 m/s): 2 vehicles at 13 m/s, 6 tasks, 2 zones, a few km
# around ArduPilot's CMAC test field.
# `mavplan demo --firmware DIR` flies it; `mavplan sitl --firmware DIR --scenario` starts it.
name: cmac-2x6-firmware
origin: {lat: -35.363261, lon: 149.165230, alt: 584}
frame: local
safety_distance: 150
mission:
  altitude: 100
  max_deviation: 10
  acceptance_radius: 40
  end: land   # PX4 fixed wings arm only with a landing (MIS_TKO_LAND_REQ)
  takeoff: true
vehicles:
  - {id: 1, position: [0, 0], heading: 0, speed: 13, max_turn_rate: 12, cost_weight: 0.01, range: 30000,
     guidance: {period: 15, damping: 0.75, wp_radius: 50}}
  - {id: 2, position: [300, 0], heading: 0, speed: 13, max_turn_rate: 12, cost_weight: 0.01, range: 30000,
     guidance: {period: 15, damping: 0.75, wp_radius: 50}}
tasks:
  - {id: t1, position: [-900, 1800], score: 50, discount: 0.001}
  - {id: t2, position: [-1300, 3200], score: 60, discount: 0.001}
  - {id: t3, position: [200, 3600], score: 40, discount: 0.001}
  - {id: t4, position: [1500, 3000], score: 50, discount: 0.001}
  - {id: t5, position: [1900, 1500], score: 60, discount: 0.001}
  - {id: t6, position: [1200, 600], score: 30, discount: 0.001}
no_fly_zones:
  - id: ridge
    polygon: [[-300, 1400], [500, 1400], [600, 2500], [-200, 2600]]
  - id: farm
    polygon: [[700, 3100], [1100, 3200], [1000, 3700], [650, 3600]]
