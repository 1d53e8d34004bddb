# Periodic wrap and open-side removal, from the domain section.
plugin: boundaries
every: 1
