# No contacts: floes pass through each other.
plugin: none
