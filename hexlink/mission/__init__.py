"""Missions: items as MAVLink carries them, their validation, files and transfer."""
