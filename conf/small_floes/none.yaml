# small_floes off: the process is not built and costs nothing.
plugin: none
