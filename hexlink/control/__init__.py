"""Pure control laws: state, command and parameters in, command out.

Nothing in this package knows about MAVLink, sockets or clocks. Controllers that need a
memory (filters, the current waypoint) take it as an argument and return the new one, so
the same code runs in-process, in the companion and in log replay, and gives the same
numbers in all three.
"""
