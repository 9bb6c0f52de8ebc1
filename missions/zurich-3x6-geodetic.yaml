# A geodetic scenario: positions are [lat, lon] in degrees (WGS84).
name: zurich-3x6-geodetic
origin: {lat: 47.397742, lon: 8.545594, alt: 488}
frame: geodetic
safety_distance: 400
mission:
  altitude: 150
  max_deviation: 15
  acceptance_radius: 30
  end: loiter
  return_home: false
  takeoff: true
vehicles:
  - {id: 1, position: [47.3977420, 8.5455940], heading: 0, speed: 30, max_turn_rate: 12, cost_weight: 0.02, range: 80000, capabilities: [camera], connection: 'udpout:127.0.0.1:14550'}
  - {id: 2, position: [47.3977144, 8.6250750], heading: 0, speed: 30, max_turn_rate: 12, cost_weight: 0.02, range: 80000, capabilities: [camera], connection: 'udpout:127.0.0.1:14551'}
  - {id: 3, position: [47.3976318, 8.7045558], heading: 0, speed: 30, max_turn_rate: 12, cost_weight: 0.02, range: 80000, capabilities: [camera, drop], connection: 'udpout:127.0.0.1:14552'}
tasks:
  - {id: T1, position: [47.4786892, 8.5190597], score: 50, discount: 0.001}
  - {id: T2, position: [47.5056685, 8.5854159], score: 60, discount: 0.001, time_window: [0, 900]}
  - {id: T3, position: [47.4966189, 8.6650391], score: 70, discount: 0.001}
  - {id: T4, position: [47.4695253, 8.7445671], score: 80, discount: 0.001, requires: drop}
  - {id: T5, position: [47.4426954, 8.6118846], score: 90, discount: 0.001, service_time: 30}
  - {id: T6, position: [47.5325287, 8.7182436], score: 100, discount: 0.001}
no_fly_zones:
  - id: airport
    polygon: [[47.4202275, 8.5588465], [47.4202160, 8.5986039], [47.4516934, 8.6052657], [47.4651958, 8.5787534], [47.4517088, 8.5522242]]
  - id: hospital
    polygon: [[47.4336710, 8.6516408], [47.4336273, 8.6914083], [47.4785995, 8.6915326], [47.4786156, 8.6782655], [47.4426379, 8.6781750], [47.4426655, 8.6516589]]
