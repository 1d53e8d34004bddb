# No integration: floes never move.
plugin: none
