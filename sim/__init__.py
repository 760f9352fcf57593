"""The plant: everything that stands in for the physical world.

``sim`` may use hexlink's data and math (airframes, geometry, metrics). Its controllers are
used where a plant and a controller meet: ``sim.closed_loop`` (the in-process runner) and
``sim.bench`` (which times them). hexlink never imports sim at import time; ``hexlink
sitl`` borrows the runner's offset and result code lazily, and ``hexlink bench`` is
``sim.bench`` by name.
"""
