# ridging off: the process is not built and costs nothing.
plugin: none
