"""The plant: everything that stands in for the physical world.

``sim`` may use hexlink's data and math (airframes, geometry, metrics); only
``sim.closed_loop`` uses its controllers. hexlink never imports sim.
"""
