reglab: 1
name: a
name: b
refiner: {icp_point_to_point: {}}
