"""The companion: plant link, vehicle state machine, controller and GCS link.

* :mod:`hexlink.companion.core`: :class:`~hexlink.companion.core.CompanionCore`, every rule
  of the companion, sans-IO (datagrams in, datagrams to send out);
* :mod:`hexlink.companion.loop`: the socket loop around it (two UDP endpoints, one poll);
* :mod:`hexlink.companion.mission_start`: load, arm and start a mission without a ground
  station (``--mission``, the SITL launcher, the golden-log recorder);
* :mod:`hexlink.companion.command`: ``hexlink companion``.

Nothing is imported here, so that importing the core never brings in the sockets.
"""

__all__: list[str] = []
