# No drag, no Coriolis, no tilt.
plugin: none
